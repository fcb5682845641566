"""One contract test over every registered generator (fakes included), plus rankers/filters."""

import sys

import numpy as np
import pytest

from graspapp.errors import GraspAppError, InputError, UnknownNameError
from graspapp.generators import GraspGenerator, list_generators, make_generator, register_generator
from graspapp.perception import observation_to_cloud
from graspapp.ranking import filter_grasps, level_first, list_rankers, make_ranker
from graspapp.robots import load_gripper
from graspapp.types import GraspSet, PointCloud

GRIPPER = load_gripper("franka_hand")


class FakeGenerator(GraspGenerator):
    """Grasps from above the cloud centroid: the smallest honest backend."""

    name = "fake"

    def __init__(self, gripper):
        self.gripper = gripper

    def generate(self, cloud, num_grasps, *, seed, observation=None):
        rng = np.random.default_rng(seed)
        poses = np.tile(np.eye(4), (num_grasps, 1, 1))
        poses[:, :3, 3] = cloud.centroid + rng.normal(0, 0.01, (num_grasps, 3)) - [0, 0, self.gripper.grasp_depth]
        return GraspSet(poses, np.full(num_grasps, 0.05), rng.uniform(size=num_grasps), cloud.frame, self.gripper.name)


register_generator("fake")(FakeGenerator)


@pytest.fixture
def cloud(box_scene):
    obs, _, _ = box_scene
    return observation_to_cloud(obs).cloud_cam, obs


@pytest.fixture
def grasp_file(tmp_path):
    poses = np.tile(np.eye(4), (7, 1, 1))
    poses[:, 2, 3] = np.linspace(0.3, 0.5, 7)
    path = tmp_path / "g.npz"
    np.savez(path, poses=poses, widths=np.full(7, 0.04), scores=np.linspace(0, 1, 7), frame="camera")
    return path


def options_for(name, grasp_file):
    if name == "file":
        return {"path": str(grasp_file)}
    if name == "external":  # a separate program that copies the file to {output}
        return {"command": f"{sys.executable} -c \"import shutil,sys; shutil.copy('{grasp_file}', sys.argv[2])\" "
                           "{input} {output}"}
    return {}


@pytest.mark.parametrize("name", list_generators())
def test_generator_contract(name, cloud, grasp_file):
    pc, obs = cloud
    gen = make_generator(name, gripper=GRIPPER, **options_for(name, grasp_file))
    g = gen.generate(pc, 20, seed=3, observation=obs)
    assert isinstance(g, GraspSet) and 0 < len(g) <= 20
    assert g.frame in (pc.frame, "world") and g.gripper == GRIPPER.name
    assert g.poses.shape == (len(g), 4, 4) and g.widths.shape == g.scores.shape == (len(g),)
    assert (g.widths <= GRIPPER.max_width + 1e-9).all()
    if gen.deterministic:
        again = gen.generate(pc, 20, seed=3, observation=obs)
        assert np.array_equal(g.poses, again.poses)


def test_unknown_generator_lists_valid_ones():
    with pytest.raises(UnknownNameError, match="valid: .*antipodal"):
        make_generator("graspnet", gripper=GRIPPER)


def test_external_failure_is_reported(cloud):
    pc, _ = cloud
    gen = make_generator("external", gripper=GRIPPER, command=f"{sys.executable} -c 'raise SystemExit(3)' {{input}} {{output}}")
    with pytest.raises(GraspAppError, match="exited 3"):
        gen.generate(pc, 5, seed=0)


def test_file_generator_validates_units_and_convention(tmp_path, cloud):
    pc, _ = cloud
    bad = tmp_path / "mm.npz"
    np.savez(bad, poses=np.tile(np.eye(4), (2, 1, 1)), widths=[40.0, 50.0], frame="camera")
    with pytest.raises(InputError, match="millimetres"):
        make_generator("file", gripper=GRIPPER, path=str(bad)).generate(pc, 5, seed=0)
    hand = tmp_path / "hand.npz"
    np.savez(hand, poses=np.tile(np.eye(4), (1, 1, 1)), widths=[0.04], frame="camera", convention="franka_hand_link")
    g = make_generator("file", gripper=GRIPPER, path=str(hand)).generate(pc, 5, seed=0)
    assert np.allclose(g.poses[0, :3, 0], [0, 1, 0])  # the hand y axis (fingers) became grasp x


def test_antipodal_grasps_straddle_the_box(cloud, box_scene):
    pc, obs = cloud
    _, half, centre = box_scene
    g = make_generator("antipodal", gripper=GRIPPER).generate(pc, 50, seed=0)
    world = g.transformed(obs.T_world_cam, "world")
    tcp = world.poses[:, :3, 3] + world.poses[:, :3, 2] * GRIPPER.grasp_depth
    # grasp centres lie inside (or within a few mm of) the box
    assert (np.abs(tcp - centre) < half + 0.006).all(axis=1).mean() > 0.9


@pytest.mark.parametrize("name", list_rankers())
def test_ranker_contract(name, cloud):
    """Scores in [0, 1], one per grasp, poses untouched; a ranker that scores grasps itself
    puts grasps on the box above the same grasps moved 4 cm off it or 3 cm into it."""
    pc, _ = cloud
    good = make_generator("antipodal", gripper=GRIPPER).generate(pc, 30, seed=0)
    off, into = good.poses.copy(), good.poses.copy()
    off[:, :3, 3] += off[:, :3, 0] * 0.04          # along the closing axis: a finger in the box
    into[:, :3, 3] += into[:, :3, 2] * 0.03        # along the approach: the palm in the box
    bad = GraspSet(np.concatenate([off, into]), np.tile(good.widths, 2), np.tile(good.scores, 2), good.frame,
                   good.gripper)
    ranker = make_ranker(name, gripper=GRIPPER)
    s, b = ranker.score(pc, good), ranker.score(pc, bad)
    assert len(s) == len(good) and np.array_equal(s.poses, good.poses)
    assert np.all((s.scores >= 0) & (s.scores <= 1))
    if name == "generator":  # keeps the backend's own scores
        assert np.array_equal(s.scores, good.scores)
    else:
        assert np.median(s.scores) > np.median(b.scores) + 0.2, (np.median(s.scores), np.median(b.scores))


def test_analytic_ranker_zeroes_colliding_grasps(cloud):
    pc, _ = cloud
    poses = np.tile(np.eye(4), (2, 1, 1))
    # grasp 0: the palm sits on the cloud's centroid (collides); grasp 1: far away (empty)
    poses[0, :3, 3] = pc.centroid - [0, 0, 0.03]
    poses[1, :3, 3] = pc.centroid + [1.0, 0, 0]
    g = GraspSet(poses, np.full(2, 0.04), np.ones(2), pc.frame)
    s = make_ranker("analytic", gripper=GRIPPER).score(pc, g)
    assert s.scores.tolist() == [0.0, 0.0]


def test_analytic_ranker_friction_cone(cloud):
    """With ``friction_cone`` (the default), grasps whose contact normals face their fingers keep their
    scores, and the same grasps on a surface whose normals are turned 60 deg out of the
    pads' cone (friction 1: 45 deg) score 0; without it, both score."""
    pc, _ = cloud
    g = make_generator("antipodal", gripper=GRIPPER).generate(pc, 30, seed=0)
    c, s = np.cos(np.radians(60)), np.sin(np.radians(60))
    axis = np.cross(g.poses[:, :3, 0].mean(0), [0.0, 0.0, 1.0])  # turn normals about an axis across the closing
    axis /= np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + s * K + (1 - c) * K @ K
    turned = PointCloud(pc.points, pc.frame, pc.normals @ R.T)
    cone = make_ranker("analytic", gripper=GRIPPER)  # the default
    plain = make_ranker("analytic", gripper=GRIPPER, friction_cone=False)
    kept = cone.score(pc, g).scores > 0
    assert kept.mean() >= 0.7, kept.mean()
    assert (cone.score(pc, g).scores[kept] == plain.score(pc, g).scores[kept]).all()
    assert (plain.score(turned, g).scores > 0).mean() > 0.8
    assert (cone.score(turned, g).scores == 0).mean() > 0.8


def test_analytic_ranker_takes_a_thin_walls_hidden_back_face_as_the_far_contact():
    """A wall seen from one side (a bowl's rim): both contacts show its one seen face, and
    the far finger meets the hidden back face, parallel to it. Held where the seen span is
    thin (11 mm), not where it is 3 cm or more (a thick object's far side is a guess) or without
    the rule (``thin_back_face=0``)."""
    rng = np.random.default_rng(0)
    n = np.array([-0.75, 0.0, np.sqrt(1 - 0.75**2)])          # faces the -x finger, 41 deg off square
    u = np.array([n[2], 0.0, -n[0]])                           # down the face
    scores = {}
    for half in (0.008, 0.03):
        pts = rng.uniform(-half, half, (400, 1)) * u + rng.uniform(-0.02, 0.02, (400, 1)) * [0.0, 1.0, 0.0]
        pc = PointCloud(pts, "world", np.tile(n, (400, 1)))
        pose = np.eye(4)
        pose[:3, 3] = [0.0, 0.0, -GRIPPER.grasp_depth]
        g = GraspSet(pose[None], np.full(1, 0.04), np.ones(1), "world")
        scores[half] = [float(make_ranker("analytic", gripper=GRIPPER, **kw).score(pc, g).scores[0])
                        for kw in ({}, {"thin_back_face": 0.0})]
    assert scores[0.008][0] > 0.3 and scores[0.008][1] == 0.0, scores
    assert scores[0.03] == [0.0, 0.0], scores


def test_analytic_ranker_min_spare(cloud):
    """Grasps that fit the box keep their scores; asking for more spare opening than the
    gripper's whole stroke leaves none."""
    pc, _ = cloud
    g = make_generator("antipodal", gripper=GRIPPER).generate(pc, 30, seed=0)
    kept = make_ranker("analytic", gripper=GRIPPER).score(pc, g).scores > 0
    assert kept.mean() >= 0.7, kept.mean()
    assert (make_ranker("analytic", gripper=GRIPPER, min_spare=GRIPPER.max_width).score(pc, g).scores == 0).all()


def test_filters_count_every_reason(cloud):
    pc, _ = cloud
    poses = np.tile(np.eye(4), (4, 1, 1))
    poses[:, :3, 3] = [5.0, 0, 1.0]
    g = GraspSet(poses, np.array([0.04, 0.2, 0.04, 0.04]), np.array([0.1, 0.9, 0.9, 0.9]), pc.frame)
    kept, rep = filter_grasps(g, pc, GRIPPER, threshold=0.5, max_reach=2.0, min_height=0.0)
    assert rep.below_threshold == 1 and rep.too_wide == 1 and rep.outside_workspace == 2 and rep.kept == 0


def test_level_closing_axes_are_tried_first():
    """Top-down grasps whose closing axis leaves the horizontal by 30, 0 and 10 deg, the
    tilted one scored highest: with a limit of 0.2 (|z component|, about 11.5 deg) the two
    level ones come first, by score; with 1 or none the order is the scores'; with the cuts
    0.1 and 0.2, 0 deg, then 10, then 30."""
    poses = []
    for deg in (30.0, 0.0, -10.0):
        a = np.radians(deg)
        x = np.array([np.cos(a), 0.0, np.sin(a)])                 # closing axis
        z = np.array([0.0, 0.0, -1.0]) + x * x[2]                  # approach down, orthogonal to x
        T = np.eye(4)
        T[:3, :3] = np.c_[x, np.cross(z / np.linalg.norm(z), x), z / np.linalg.norm(z)]
        poses.append(T)
    g = GraspSet(np.stack(poses), np.full(3, 0.04), np.array([0.9, 0.5, 0.7]), "world")
    assert np.allclose(level_first(g, 0.2).scores, [0.7, 0.5, 0.9])
    assert np.allclose(level_first(g, 1.0).scores, [0.9, 0.7, 0.5])
    assert np.allclose(level_first(g, ()).scores, [0.9, 0.7, 0.5])
    assert np.allclose(level_first(g, (0.1, 0.2)).scores, [0.5, 0.7, 0.9])   # 0 deg, then 10, then 30


def test_level_first_is_the_robots_own_unless_the_config_sets_it():
    """Unset, ranking.level_first is the robot file's (the UR10e's two groups, the FR3's one),
    in the pipeline and in the config a run folder keeps (JSON and TOML); set, it stands;
    cuts out of order or outside [0, 1] are refused, naming the key."""
    from graspapp.cli.common import config_toml
    from graspapp.cli.trial import result_config
    from graspapp.errors import ConfigError
    from graspapp.pipeline import PipelineConfig, RankingConfig, with_robot_defaults
    assert with_robot_defaults(PipelineConfig(robot="ur10e")).ranking.level_first == (0.1, 0.2)
    assert with_robot_defaults(PipelineConfig(robot="fr3")).ranking.level_first == (0.2,)
    assert result_config(PipelineConfig(robot="ur10e"))["ranking"]["level_first"] == [0.1, 0.2]
    assert "level_first = [0.1, 0.2]" in config_toml(PipelineConfig(robot="ur10e"))
    given = PipelineConfig(robot="ur10e", ranking=RankingConfig(level_first=()))
    assert with_robot_defaults(given).ranking.level_first == ()
    for bad in ((0.2, 0.1), (0.1, 1.5)):
        with pytest.raises(ConfigError, match="ranking.level_first"):
            RankingConfig(level_first=bad)


def test_support_filter_allows_what_backing_off_clears():
    """A top-down grasp whose fingertips reach 1 cm into the support under the object is
    dropped, unless the planner may back it off 2 cm; beside the support it is kept."""
    top = 0.08
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])                    # approach straight down
    pose[:3, 3] = [0.5, 0.0, top - 0.01 + GRIPPER.finger_tip_z]  # fingertips 1 cm below the top
    beside = pose.copy()
    beside[0, 3] = 2.0
    g = GraspSet(np.stack([pose, beside]), np.full(2, 0.04), np.ones(2), "world")
    cloud = PointCloud(np.array([[5.0, 5.0, 5.0]]), "world")
    support = (np.array([0.41, -0.09]), np.array([0.59, 0.09]), top)
    limits = dict(threshold=0.5, max_reach=5.0, min_height=0.0, support=support)
    _, rep = filter_grasps(g, cloud, GRIPPER, **limits)
    assert rep.into_support == 1 and rep.kept == 1
    _, rep = filter_grasps(g, cloud, GRIPPER, **limits, backoff=0.02)
    assert rep.into_support == 0 and rep.kept == 2


def test_file_grasps_for_another_gripper_keep_their_centres(tmp_path, cloud):
    """Franka-hand grasps in a file, run on the UR10e's pinch gripper: the pipeline moves
    them keeping each grasp centre and the axes, whatever the orientation."""
    from scipy.spatial.transform import Rotation

    from graspapp.geometry.gripper import grasp_centres
    from graspapp.pipeline import Pipeline, PipelineConfig
    from graspapp.perception import observation_to_cloud

    pc, obs = cloud
    path = tmp_path / "franka.npz"
    poses = np.tile(np.eye(4), (5, 1, 1))
    poses[:, :3, :3] = Rotation.random(5, random_state=1).as_matrix()
    poses[:, :3, 3] = np.random.default_rng(1).uniform(-0.1, 0.1, (5, 3)) + [0, 0, 0.5]
    np.savez(path, poses=poses, widths=np.full(5, 0.04), frame="camera", gripper="franka_hand")
    pinch = load_gripper("pinch_85")
    g = make_generator("file", gripper=pinch, path=str(path)).generate(pc, 5, seed=0)
    assert g.gripper == "franka_hand"  # the pipeline converts to the robot's gripper
    pipe = Pipeline(PipelineConfig(robot="ur10e", generator=PipelineConfig().generator.__class__(name="antipodal")))
    world = pipe.to_world(g, observation_to_cloud(obs).T_world_cam)
    assert world.gripper == "pinch_85" and pinch.grasp_depth != GRIPPER.grasp_depth
    expected = (obs.T_world_cam @ np.c_[grasp_centres(poses, GRIPPER), np.ones(5)].T).T[:, :3]
    assert np.allclose(grasp_centres(world.poses, pinch), expected, atol=1e-9)
    assert np.allclose(world.poses[:, :3, :3], obs.T_world_cam[:3, :3] @ poses[:, :3, :3], atol=1e-9)


def test_rankers_resolve_in_a_fresh_process_and_errors_pickle():
    # eval workers are spawned processes: `classifier` must resolve without importing generators first
    import pickle
    import subprocess
    import sys

    from graspapp.errors import UnknownNameError
    r = subprocess.run([sys.executable, "-c", "from graspapp.ranking import list_rankers; print(list_rankers())"],
                       capture_output=True, text=True, timeout=120)
    assert "classifier" in r.stdout, r.stderr[-500:]
    e = pickle.loads(pickle.dumps(UnknownNameError("ranker", "nope", ["b", "a"])))
    assert str(e) == "unknown ranker 'nope'; valid: a, b" and e.known == ["a", "b"]
