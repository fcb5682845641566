"""The pick sequence, written once against the hardware interface."""

from graspapp.execution.pick import execute_pick

__all__ = ["execute_pick"]
