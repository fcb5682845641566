"""The weights shipped in graspapp/weights load without pickle and produce grasps that hold
in the physics test on a known object (a 5 x 4 x 8 cm box seen from one side)."""

import numpy as np
import pytest
import trimesh

from graspapp.data.render import render_views
from graspapp.generators import make_generator
from graspapp.generators.learned import WEIGHTS_DIR, list_weights
from graspapp.geometry.gripper import grasp_centres
from graspapp.ranking import make_ranker
from graspapp.robots import load_gripper
from graspapp.sim.grasp_test import GraspObject, GraspTester
from graspapp.types import PointCloud

GRIPPER = load_gripper("franka_hand")


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    path = tmp_path_factory.mktemp("box") / "box.obj"
    mesh = trimesh.creation.box((0.05, 0.04, 0.08))
    mesh.export(path)
    T, pts = render_views(mesh, 1, np.random.default_rng(4))[0]
    with GraspTester(GRIPPER, GraspObject.from_mesh(path, 1.0, 150.0 * 0.05 * 0.04 * 0.08)) as tester:
        yield PointCloud(pts, "object"), tester


def test_the_default_weights_are_shipped_with_cards():
    assert {"graspldm_single", "graspldm_full"} <= set(list_weights())
    for part in ("vae", "ddm", "task", "classifier"):
        assert (WEIGHTS_DIR / "graspldm_single" / f"{part}.safetensors").exists()
    assert (WEIGHTS_DIR / "graspldm_single" / "MODEL_CARD.md").exists()
    total = sum(f.stat().st_size for f in WEIGHTS_DIR.rglob("*.safetensors"))
    assert total <= 25e6


@pytest.mark.parametrize("sampler", ["ddim", "dpmsolver++"])
def test_shipped_model_grasps_a_box_and_the_classifier_scores_holds_higher(box, sampler):
    """Bars set below what the shipped weights measure (README): an untrained model holds
    none of these grasps; ours hold 26-28 %, and the classifier scores the holds higher."""
    cloud, tester = box
    gs = make_generator("graspldm", GRIPPER, sampler=sampler).generate(cloud, 50, seed=0)
    assert len(gs) == 50 and np.isfinite(gs.poses).all() and (gs.widths <= GRIPPER.max_width).all()
    centres = grasp_centres(gs.poses, GRIPPER)
    assert np.median(np.linalg.norm(centres[:, None] - cloud.points[None], axis=2).min(1)) < 0.025
    ok = np.array([tester.test(T).success for T in gs.poses])
    assert ok.mean() >= 0.1, f"{sampler}: {ok.mean():.2f} of 50 grasps held"
    scores = make_ranker("classifier", GRIPPER).score(cloud, gs).scores
    assert scores[ok].mean() > scores[~ok].mean(), f"holds {scores[ok].mean():.3f} vs drops {scores[~ok].mean():.3f}"
