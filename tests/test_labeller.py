"""The floating-gripper physics test: known outcomes and determinism."""

import numpy as np
import pytest
import trimesh

from graspapp.geometry.se3 import make_pose
from graspapp.robots import load_gripper
from graspapp.labeller import GraspTester, GraspObject

GRIPPER = load_gripper("franka_hand")


@pytest.fixture(scope="module")
def tester(tmp_path_factory):
    path = tmp_path_factory.mktemp("obj") / "box.obj"
    trimesh.creation.box((0.05, 0.04, 0.08)).export(path)   # centred on the origin
    with GraspTester(GRIPPER, GraspObject.from_mesh(path, 1.0, 0.1)) as t:
        yield t


def top_down(x_offset=0.0, depth=0.02):
    """Approach -z from above the box, closing along its 5 cm side, centre ``depth`` below the top."""
    R = np.diag([1.0, -1.0, -1.0])
    centre = np.array([x_offset, 0.0, 0.04 - depth])
    return make_pose(R, centre - R[:, 2] * GRIPPER.grasp_depth)


def test_centred_grasp_holds(tester):
    r = tester.test(top_down())
    assert r.success and not r.penetration_at_spawn
    assert 0.045 < r.final_width < 0.055
    assert r.motion_shaking_linear < 0.01


def test_grasp_in_free_space_fails(tester):
    T = top_down()
    T[:3, 3] += [0.3, 0.0, 0.0]
    r = tester.test(T)
    assert not r.success and not r.penetration_at_spawn and r.final_width < 0.002


def test_grasp_through_the_object_fails_at_spawn(tester):
    r = tester.test(top_down(x_offset=0.03))   # a finger inside the box
    assert not r.success and r.penetration_at_spawn


def test_labels_are_deterministic(tester):
    a, b = tester.test(top_down(depth=0.01)), tester.test(top_down(depth=0.01))
    assert a == b


def test_a_result_does_not_depend_on_the_tests_before_it(tmp_path):
    """Contact state left by one test (cached contact points warm-start the solver) must not
    reach the next: the same grasps in reverse order give the same results, field by field."""
    from graspapp.data.objects import make_object
    from graspapp.data.sampling import sample_candidates

    obj = make_object("bowl", np.random.default_rng(0), 0)
    path = tmp_path / "bowl.obj"
    obj.mesh.export(path)
    grasps = sample_candidates(obj.mesh, GRIPPER, 60, np.random.default_rng(1), 0.0, 1.0)
    with GraspTester(GRIPPER, GraspObject.from_mesh(path, 1.0, 0.1)) as t:
        free = [T for T in grasps if not t.collides_at_spawn(T)][:16]
        forward = [t.test(T) for T in free]
        backward = [t.test(T) for T in free[::-1]][::-1]
    assert len(free) >= 8 and sum(r.success for r in forward) >= 4
    assert forward == backward
