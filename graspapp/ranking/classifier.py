"""The ``classifier`` ranker: success probabilities from the GraspClassifier trained with
the GraspLDM weights (``graspapp train classifier``), grasps converted to its gripper.

Example::

    ranked = make_ranker("classifier", gripper=g).score(cloud, grasps).sorted()
"""

from __future__ import annotations

import numpy as np
import torch

from graspapp.errors import InputError
from graspapp.geometry.gripper import change_gripper
from graspapp.models.checkpoint import DEFAULT_WEIGHTS, load_models, resolve_weights
from graspapp.perception.cloud import model_input_points
from graspapp.ranking.rankers import GraspRanker, register_ranker
from graspapp.robots import GripperSpec, load_gripper
from graspapp.types import GraspSet, PointCloud


@register_ranker("classifier")
class ClassifierRanker(GraspRanker):
    """Success probabilities from the GraspClassifier (grasps converted to its gripper)."""

    name = "classifier"
    default_threshold = 0.5  # a success probability

    def __init__(self, gripper: GripperSpec, weights: str = DEFAULT_WEIGHTS, num_points: int = 1024,
                 batch: int = 256, seed: int = 0):
        self.gripper, self.run = gripper, resolve_weights(weights)
        self.model, card = load_models(self.run, "classifier")
        self.model_gripper = load_gripper(card["classifier"]["gripper"])
        self.num_points, self.batch, self.seed = num_points, batch, seed

    def score(self, cloud: PointCloud, grasps: GraspSet, hidden: np.ndarray | None = None) -> GraspSet:
        """``hidden`` is not used: the classifier sees the observed cloud, as in training."""
        if cloud.frame != grasps.frame:
            raise InputError(f"cloud frame '{cloud.frame}' and grasp frame '{grasps.frame}' differ")
        if len(grasps) == 0:
            return grasps
        poses = grasps.poses
        if grasps.gripper != self.model_gripper.name:
            poses = change_gripper(poses, load_gripper(grasps.gripper), self.model_gripper)
        pts = model_input_points(cloud, self.num_points, self.seed)
        c = pts.mean(axis=0)
        rel = poses.copy()
        rel[:, :3, 3] -= c
        x = torch.as_tensor(pts - c, dtype=torch.float32)[None]
        probs = []
        with torch.no_grad():
            for k in range(0, len(rel), self.batch):
                T = torch.as_tensor(rel[k:k + self.batch], dtype=torch.float32)[None]
                probs.append(torch.sigmoid(self.model(x, T))[0].double().numpy())
        return grasps.with_scores(np.concatenate(probs))
