import numpy as np
import pytest

from graspapp.data.generate import DataPreset, generate
from graspapp.data.render import render_dataset
from graspapp.geometry.grasp_vector import decode_grasps
from graspapp.training.datasets import GraspDataset, augment


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    generate(DataPreset(families=("cube", "cylinder"), objects_per_family=2, candidates_per_object=40), out)
    render_dataset(out, views=3)
    return out


def test_augment_moves_cloud_and_grasps_together():
    rng = np.random.default_rng(0)
    pts = rng.normal(0, 0.03, (500, 3))
    T = np.tile(np.eye(4), (4, 1, 1))
    T[:, :3, 3] = pts[:4]
    p2, T2 = augment(pts, T, rng, jitter=0.0, max_dropout=0.0)
    # rigid: distances between grasp origins and cloud points are preserved
    assert np.allclose(np.linalg.norm(p2[:10] - T2[0, :3, 3], axis=1), np.linalg.norm(pts[:10] - T[0, :3, 3], axis=1))
    assert np.allclose(T2[:, :3, 3], p2[:4])


@pytest.mark.parametrize("view", ["full", "single"])
def test_items_are_normalised_and_decode_back(dataset, view):
    ds = GraspDataset(dataset, split="train", view=view, num_points=256, grasps_per_item=16, augment=True)
    item = ds[0]
    assert item["points"].shape == (256, 3) and item["grasps"].shape == (16, 6)
    assert abs(item["points"].mean(axis=0)).max() < 1e-4        # centred
    assert np.abs(item["points"]).max() < 10                      # scaled by 0.05 m
    poses = decode_grasps(item["grasps"].astype(float), item["centroid"].astype(float))
    assert np.allclose(np.linalg.det(poses[:, :3, :3]), 1.0, atol=1e-5)
    assert item["success"].all()                                  # positives only by default
    assert np.isfinite(item["widths"]).all() and (item["widths"] >= 0).all()
