"""Perception: a masked depth image -> the object's point cloud (camera and world frames)."""

from graspapp.perception.cloud import (PerceptionConfig, PerceptionResult, mirrored_far_side, observation_to_cloud,
                                      support_columns)

__all__ = ["PerceptionConfig", "PerceptionResult", "mirrored_far_side", "observation_to_cloud", "support_columns"]
