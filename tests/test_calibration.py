"""Hand-eye calibration in PyBullet: a rendered ChArUco board, a known camera mount (the
URDF's), views from IK poses; the solved mount within 0.5 deg and 2 mm, and the result
written into (and read back from) the robot's TOML."""

import shutil

import numpy as np
import pytest

from graspapp.calibration import angle_deg, charuco_board, sim_views, solve_hand_eye, write_hand_eye
from graspapp.robots import robots_dir


@pytest.mark.parametrize("robot", ["fr3", "ur10e"])
def test_hand_eye_recovers_the_mount(robot):
    board = charuco_board("7x5:0.03:0.022")
    tools, boards, truth = sim_views(robot, board, 10, seed=1)
    assert len(boards) == 10
    X, res = solve_hand_eye(tools, boards)
    assert angle_deg(truth[:3, :3].T @ X[:3, :3]) <= 0.5
    assert np.linalg.norm(truth[:3, 3] - X[:3, 3]) <= 0.002
    assert res["views"] == 10 and res["board_spread_mm_max"] < 5.0


def test_a_wrong_view_shows_in_the_residuals():
    board = charuco_board("7x5:0.03:0.022")
    tools, boards, _ = sim_views("fr3", board, 8, seed=2)
    _, good = solve_hand_eye(tools, boards)
    boards[3] = boards[3].copy()
    boards[3][:3, 3] += [0.02, 0, 0]                 # one view's board pose 2 cm off
    _, bad = solve_hand_eye(tools, boards)
    assert bad["board_spread_mm_max"] > 3 * good["board_spread_mm_max"]


def test_the_result_goes_into_the_robot_file(tmp_path, monkeypatch):
    from graspapp.robots import load_robot

    shutil.copytree(robots_dir(), tmp_path / "robots")
    monkeypatch.setenv("GRASPAPP_ROBOTS", str(tmp_path / "robots"))
    load_robot.cache_clear()
    T = np.eye(4)
    T[:3, 3] = [0.01, 0.06, 0.05]
    for k in range(2):                                   # written twice: one table, the newer
        write_hand_eye(tmp_path / "robots" / "fr3.toml", "fr3_grasp", T, {"views": 12 + k, "board_spread_mm_rms": 0.5})
    text = (tmp_path / "robots" / "fr3.toml").read_text()
    assert text.count("[hand_eye]") == 1
    he = load_robot("fr3").hand_eye
    assert he.frame == "fr3_grasp" and he.views == 13 and np.allclose(he.T_frame_cam, T)
    load_robot.cache_clear()


def test_bad_board_spec_is_one_line():
    from graspapp.errors import InputError
    with pytest.raises(InputError, match="COLSxROWS"):
        charuco_board("seven by five")
