"""The weights shipped in graspapp/weights load without pickle and produce grasps that hold
in the physics test on a known object (a 5 x 4 x 8 cm box seen by four cameras)."""

import numpy as np
import pytest
import trimesh

from graspapp.data.render import render_views
from graspapp.errors import InputError
from graspapp.generators import make_generator
from graspapp.models.checkpoint import WEIGHTS_DIR, list_weights
from graspapp.geometry.gripper import grasp_centres
from graspapp.ranking import make_ranker
from graspapp.robots import load_gripper
from graspapp.labeller import GraspObject, GraspTester
from graspapp.types import PointCloud

GRIPPER = load_gripper("franka_hand")


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    path = tmp_path_factory.mktemp("box") / "box.obj"
    mesh = trimesh.creation.box((0.05, 0.04, 0.08))
    mesh.export(path)
    views = render_views(mesh, 4, np.random.default_rng(4))
    with GraspTester(GRIPPER, GraspObject.from_mesh(path, 1.0, 150.0 * 0.05 * 0.04 * 0.08)) as tester:
        yield [PointCloud(pts, "object", viewpoint=T[:3, 3]) for T, pts in views], tester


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
    none of these grasps; ours hold 50-84 % per view (71 % over the four; 32-66 % before
    shape guidance), and the classifier scores the holds higher (0.80 against 0.67-0.69)."""
    clouds, tester = box
    gen, ranker = make_generator("graspldm", GRIPPER, sampler=sampler), make_ranker("classifier", GRIPPER)
    ok, scores = [], []
    for cloud in clouds:
        gs = gen.generate(cloud, 50, seed=0)
        assert len(gs) == 50 and np.isfinite(gs.poses).all() and (gs.widths <= GRIPPER.max_width).all()
        centres = grasp_centres(gs.poses, GRIPPER)
        assert np.median(np.linalg.norm(centres[:, None] - cloud.points[None], axis=2).min(1)) < 0.025
        ok.append([tester.test(T).success for T in gs.poses])
        scores.append(ranker.score(cloud, gs).scores)
    ok, scores = np.concatenate(ok).astype(bool), np.concatenate(scores)
    assert ok.mean() >= 0.4, f"{sampler}: {ok.mean():.2f} of the grasps held"
    assert scores[ok].mean() > scores[~ok].mean() + 0.05, f"holds {scores[ok].mean():.3f} vs drops {scores[~ok].mean():.3f}"


def test_clearance_moves_only_grasps_that_touch_the_cloud_and_they_hold_more(box):
    """With ``clearance`` alone (no mirror, no oversampling) the decoded grasps that come
    within 3 mm of the observed box move off it (the rest stay as decoded) and more of them
    hold than with ``clearance=0``."""
    from graspapp.geometry.gripper import gripper_regions, points_in_grasp_frames
    from graspapp.perception.cloud import model_input_points
    clouds, tester = box
    raw_gen, gen = make_generator("graspldm", GRIPPER, clearance=0.0), make_generator("graspldm", GRIPPER, mirror=False,
                                                                                       oversample=1)
    held = np.zeros(2)
    for cloud in clouds:
        raw, cleared = raw_gen.generate(cloud, 50, seed=1), gen.generate(cloud, 50, seed=1)
        pts = model_input_points(cloud, 1024, 1)  # the points the generator sees
        touching = [gripper_regions(points_in_grasp_frames(p, pts), GRIPPER, GRIPPER.max_width, margin=0.003)[0].any(1)
                    for p in (raw.poses, cleared.poses)]
        same = np.isclose(raw.poses, cleared.poses).all(axis=(1, 2))
        assert same[~touching[0]].all() and not touching[1][~same].any()
        held += [np.mean([tester.test(T).success for T in gs.poses]) for gs in (raw, cleared)]
    assert held[1] > held[0], f"held {held / len(clouds)} (raw, cleared)"


def test_oversampling_keeps_grasps_clear_of_the_seen_and_mirrored_box_and_more_hold(box):
    """The default ``mirror`` + oversampling (draw 100, keep the 50 clear of the seen and
    the mirrored far side first) holds more than the clearance step alone: 0.89 against 0.79
    of the grasps over the four views (0.81 with the mirror alone)."""
    from graspapp.geometry.gripper import CLEAR, clear_of_points
    from graspapp.perception.cloud import mirrored_far_side, model_input_points
    clouds, tester = box
    base, gen = make_generator("graspldm", GRIPPER, mirror=False, oversample=1), make_generator("graspldm", GRIPPER)
    held = np.zeros(2)
    for cloud in clouds:
        gs = gen.generate(cloud, 50, seed=1)
        pts = model_input_points(cloud, 1024, 1)  # the points the generator sees
        state = clear_of_points(gs.poses, np.r_[pts, mirrored_far_side(pts, cloud.viewpoint)], GRIPPER, 0.003)[1]
        assert len(gs) == 50 and (state == CLEAR).mean() >= 0.9
        held += [np.mean([tester.test(T).success for T in g.poses]) for g in (base.generate(cloud, 50, seed=1), gs)]
    assert held[1] > held[0] + 0.2, f"held {held / len(clouds)} (clearance alone, mirror + oversample)"
    assert make_generator("graspldm", GRIPPER, clearance=0.0).oversample == 1  # the generator as trained
    with pytest.raises(InputError, match="oversample must be 1"):
        make_generator("graspldm", GRIPPER, oversample=0.5)


def test_shipped_task_model_puts_grasps_in_the_requested_region(box):
    """Classifier-free guidance (w = 2) puts 97-100 % of the grasps where asked on the upright
    box, without guidance 79.5-98 % (README: precision 0.960 with guidance on held-out
    objects; 0.941 against 0.811 on the previous model)."""
    from graspapp.data.sampling import region_labels
    from graspapp.generators.learned import TASKS
    clouds, _ = box
    mesh = trimesh.creation.box((0.05, 0.04, 0.08))
    for i, task in enumerate(TASKS):
        gen = make_generator("graspldm", GRIPPER, task=task)
        share = np.mean([(region_labels(gen.generate(c, 50, seed=0).poses, mesh) == i).mean() for c in clouds])
        assert share >= 0.9, f"{task}: {share:.2f} of the grasps in the requested region"


def test_task_sampling_on_a_camera_frame_cloud_uses_the_cameras_up(box):
    """The same grasps whether the cloud comes in the upright object frame or in a tilted
    camera frame with the observation's camera pose; without that pose it is refused."""
    from scipy.spatial.transform import Rotation

    from graspapp.types import CameraIntrinsics, Observation
    cloud = box[0][0]
    T_wc = np.eye(4)
    T_wc[:3, :3] = Rotation.from_euler("xyz", [2.2, -0.4, 0.9]).as_matrix()
    obs = Observation(np.ones((4, 4), np.float32), np.ones((4, 4), bool), CameraIntrinsics(2, 2, 2, 2, 4, 4), T_wc)
    in_cam = cloud.transformed(np.linalg.inv(T_wc), "camera")
    gen = make_generator("graspldm", GRIPPER, task="top", steps=20)
    upright = gen.generate(cloud, 20, seed=1).poses
    assert np.allclose(T_wc @ gen.generate(in_cam, 20, seed=1, observation=obs).poses, upright, atol=1e-4)
    with pytest.raises(InputError, match="which way is up"):
        gen.generate(in_cam, 20, seed=1)


def test_more_grasps_are_drawn_only_while_too_few_are_clear(box, monkeypatch):
    """``oversample=4`` (the default) draws batches of twice the grasps asked for until as many
    are clear as decoded, at most 4x: one batch on the box's views at the 3 mm clearance, two
    at 10 mm, and then the grasps no offset frees come last."""
    from graspapp.geometry.gripper import CLEAR, clear_of_points
    from graspapp.perception.cloud import mirrored_far_side, model_input_points
    clouds, _ = box
    gen, strict = make_generator("graspldm", GRIPPER), make_generator("graspldm", GRIPPER, clearance=0.01)
    sizes, decode = [], gen.vae.decode
    monkeypatch.setattr(gen.vae, "decode", lambda z, shape: (sizes.append(len(z)), decode(z, shape))[1])
    for cloud in clouds:
        sizes.clear()
        assert len(gen.generate(cloud, 50, seed=1)) == 50 and sizes == [100]
        sizes.clear()
        gs = strict.generate(cloud, 50, seed=1)
        assert len(gs) == 50 and sizes == [100, 100]
        pts = model_input_points(cloud, 1024, 1)
        state = clear_of_points(gs.poses, np.r_[pts, mirrored_far_side(pts, cloud.viewpoint)], GRIPPER, 0.01,
                                max_shift=0.0, max_back=0.0)[1]
        assert (np.diff((state == CLEAR).astype(int)) <= 0).all(), state   # clear (as decoded or moved) first
