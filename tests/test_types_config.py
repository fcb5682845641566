import dataclasses

import numpy as np
import pytest

from graspapp.config import ConfigError, apply_overrides, from_dict, load_config
from graspapp.errors import InputError
from graspapp.pipeline import PipelineConfig
from graspapp.types import CameraIntrinsics, GraspSet, JointTrajectory, Observation, PointCloud


def test_pointcloud_validates_shape_and_nan():
    with pytest.raises(InputError, match="shape"):
        PointCloud(np.zeros((5, 2)), "camera")
    with pytest.raises(InputError, match="NaN"):
        PointCloud(np.full((5, 3), np.nan), "camera")


def test_graspset_rejects_non_rigid_and_negative_width():
    with pytest.raises(InputError, match="rigid"):
        GraspSet(np.zeros((2, 4, 4)), np.zeros(2), np.zeros(2), "world")
    with pytest.raises(InputError, match="widths"):
        GraspSet(np.tile(np.eye(4), (2, 1, 1)), -np.ones(2), np.zeros(2), "world")


def test_graspset_transform_and_sort():
    g = GraspSet(np.tile(np.eye(4), (3, 1, 1)), np.full(3, 0.04), np.array([0.1, 0.9, 0.5]), "camera")
    T = np.eye(4)
    T[:3, 3] = [1, 2, 3]
    w = g.transformed(T, "world").sorted()
    assert w.frame == "world" and np.allclose(w.poses[:, :3, 3], [1, 2, 3])
    assert w.scores.tolist() == [0.9, 0.5, 0.1]


def test_observation_checks_shapes(tmp_path):
    K = CameraIntrinsics.from_fov(64, 48, 45.0)
    with pytest.raises(InputError, match="mask shape"):
        Observation(np.ones((48, 64)), np.ones((40, 64), bool), K)
    with pytest.raises(InputError, match="intrinsics"):
        Observation(np.ones((48, 60)), np.ones((48, 60), bool), K)
    obs = Observation(np.ones((48, 64)), np.ones((48, 64), bool), K, rgb=np.zeros((48, 64, 3), np.uint8))
    obs.save(tmp_path / "o.npz")
    back = Observation.load(tmp_path / "o.npz")
    assert np.array_equal(back.depth, obs.depth) and back.intrinsics == K


def test_trajectory_concatenation():
    a = JointTrajectory(("j",), 0.01, np.zeros((3, 1)), np.zeros((3, 1)), np.zeros((3, 1)))
    assert len(a.concatenate(a).positions) == 5


def test_config_unknown_key_lists_valid_ones():
    with pytest.raises(ConfigError, match="valid"):
        from_dict(PipelineConfig, {"ranking": {"treshold": 0.5}})


def test_config_overrides_and_types(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("robot = 'ur10e'\n[ranking]\nthreshold = 0.4\n")
    cfg = load_config(PipelineConfig, p, ["ranking.threshold=0.6", "generator.options.file.path=g.npz"])
    assert cfg.robot == "ur10e" and cfg.ranking.threshold == 0.6
    assert cfg.generator.options == {"file": {"path": "g.npz"}}
    with pytest.raises(ConfigError, match="number"):
        from_dict(PipelineConfig, apply_overrides({}, ["ranking.threshold=high"]))
    assert dataclasses.asdict(cfg)["planner"]["pregrasp_offset"] == 0.10
