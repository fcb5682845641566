"""One contract test over every registered generator (fakes included), plus rankers/filters."""

import sys

import numpy as np
import pytest

from graspapp.errors import GraspAppError, InputError, UnknownNameError
from graspapp.generators import GraspGenerator, list_generators, make_generator, register_generator
from graspapp.perception import observation_to_cloud
from graspapp.ranking import filter_grasps, list_rankers, make_ranker
from graspapp.robots import load_gripper
from graspapp.types import GraspSet

GRIPPER = load_gripper("franka_hand")


class FakeGenerator(GraspGenerator):
    """Grasps from above the cloud centroid: the smallest honest backend."""

    name = "fake"

    def __init__(self, gripper, **_):
        self.gripper = gripper

    def generate(self, cloud, num_grasps, *, seed, observation=None):
        rng = np.random.default_rng(seed)
        poses = np.tile(np.eye(4), (num_grasps, 1, 1))
        poses[:, :3, 3] = cloud.centroid + rng.normal(0, 0.01, (num_grasps, 3)) - [0, 0, self.gripper.grasp_depth]
        return GraspSet(poses, np.full(num_grasps, 0.05), rng.uniform(size=num_grasps), cloud.frame, self.gripper.name)


register_generator("fake")(lambda gripper, **o: FakeGenerator(gripper, **o))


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
    pc, _ = cloud
    g = make_generator("antipodal", gripper=GRIPPER).generate(pc, 30, seed=0)
    s = make_ranker(name, gripper=GRIPPER).score(pc, g)
    assert len(s) == len(g) and np.isfinite(s.scores).all()


def test_analytic_ranker_zeroes_colliding_grasps(cloud):
    pc, _ = cloud
    poses = np.tile(np.eye(4), (2, 1, 1))
    # grasp 0: the palm sits on the cloud's centroid (collides); grasp 1: far away (empty)
    poses[0, :3, 3] = pc.centroid - [0, 0, 0.03]
    poses[1, :3, 3] = pc.centroid + [1.0, 0, 0]
    g = GraspSet(poses, np.full(2, 0.04), np.ones(2), pc.frame)
    s = make_ranker("analytic", gripper=GRIPPER).score(pc, g)
    assert s.scores.tolist() == [0.0, 0.0]


def test_filters_count_every_reason(cloud):
    pc, _ = cloud
    poses = np.tile(np.eye(4), (4, 1, 1))
    poses[:, :3, 3] = [5.0, 0, 1.0]
    g = GraspSet(poses, np.array([0.04, 0.2, 0.04, 0.04]), np.array([0.1, 0.9, 0.9, 0.9]), pc.frame)
    kept, rep = filter_grasps(g, pc, GRIPPER, threshold=0.5, max_reach=2.0, min_height=0.0)
    assert rep.below_threshold == 1 and rep.too_wide == 1 and rep.outside_workspace == 2 and rep.kept == 0


def test_file_grasps_for_another_gripper_keep_their_centres(tmp_path, cloud):
    from graspapp.geometry.gripper import grasp_centres
    pc, _ = cloud
    path = tmp_path / "franka.npz"
    poses = np.tile(np.eye(4), (3, 1, 1))
    np.savez(path, poses=poses, widths=np.full(3, 0.04), frame="camera", gripper="franka_hand")
    pinch = load_gripper("pinch_85")
    g = make_generator("file", gripper=pinch, path=str(path)).generate(pc, 5, seed=0)
    assert g.gripper == "franka_hand"  # the pipeline converts to the robot's gripper
    assert np.allclose(grasp_centres(g.poses, GRIPPER), [0, 0, 0.1034])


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
