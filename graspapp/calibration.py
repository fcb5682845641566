"""Eye-in-hand calibration with a ChArUco board: where the camera sits on the hand.

The arm visits N poses looking at a board lying in the cell (computed around the board, or
taught by hand); at each, the board's pose in the camera comes from the ChArUco corners
(OpenCV aruco + solvePnP) and the tool's pose in the base from the joints (forward
kinematics); ``cv2.calibrateHandEye`` (Tsai, then refined with Park) solves AX = XB for
``T_tool_cam``, the camera's optical frame in the robot's tool frame. Residuals: the board's
pose in the base frame predicted from every view should be one pose; its spread (mm and
degrees, RMS and max) is reported and written with the result.

The result goes into the robot's TOML as ``[hand_eye]`` (frame, T, residuals); the real-arm
commands then take the camera pose from it instead of the URDF's nominal camera mount.

Example::

    board = charuco_board("7x5:0.03:0.022")
    T_cam_board = board_pose(rgb, K, board)
    T_tool_cam, residuals = solve_hand_eye(T_base_tools, T_cam_boards)
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np

from graspapp.errors import InputError
from graspapp.geometry.se3 import invert, look_at

DICTIONARY = cv2.aruco.DICT_5X5_100


def charuco_board(spec: str = "7x5:0.03:0.022"):
    """``COLSxROWS:SQUARE_M:MARKER_M`` -> a cv2.aruco.CharucoBoard (DICT_5X5_100)."""
    m = re.fullmatch(r"(\d+)x(\d+):([\d.]+):([\d.]+)", spec)
    if not m:
        raise InputError(f"board '{spec}' must look like COLSxROWS:SQUARE_M:MARKER_M, e.g. 7x5:0.03:0.022")
    cols, rows, square, marker = int(m[1]), int(m[2]), float(m[3]), float(m[4])
    if not (0 < marker < square < 0.2 and cols >= 3 and rows >= 3):
        raise InputError(f"board '{spec}': need 3+ squares each way and 0 < marker < square < 0.2 m")
    return cv2.aruco.CharucoBoard((cols, rows), square, marker, cv2.aruco.getPredefinedDictionary(DICTIONARY))


def board_pose(rgb: np.ndarray, K: np.ndarray, board, min_corners: int = 6) -> np.ndarray | None:
    """T_cam_board (4, 4) from the ChArUco corners seen in ``rgb`` (None: board not seen).
    Board frame: origin at its first corner, x along the columns, y along the rows, z into
    the board (OpenCV's)."""
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) if rgb.ndim == 3 else rgb
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(gray)
    if ids is None or len(ids) < min_corners:
        return None
    obj = board.getChessboardCorners()[ids.ravel()]
    ok, rvec, tvec = cv2.solvePnP(obj, corners.reshape(-1, 2), K, None, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return None
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.ravel()
    return T


def angle_deg(R: np.ndarray) -> float:
    """The rotation angle of R (3, 3) in degrees."""
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def solve_hand_eye(T_base_tool: list[np.ndarray], T_cam_board: list[np.ndarray]) -> tuple[np.ndarray, dict]:
    """T_tool_cam from paired views, and the residuals of the board's pose in the base."""
    if len(T_base_tool) < 4 or len(T_base_tool) != len(T_cam_board):
        raise InputError(f"hand-eye calibration needs 4 or more views with the board seen, got {len(T_cam_board)}")
    Rg = [T[:3, :3] for T in T_base_tool]
    tg = [T[:3, 3] for T in T_base_tool]
    Rt = [T[:3, :3] for T in T_cam_board]
    tt = [T[:3, 3] for T in T_cam_board]
    R, t = cv2.calibrateHandEye(Rg, tg, Rt, tt, method=cv2.CALIB_HAND_EYE_PARK)
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, t.ravel()
    boards = [Tg @ X @ Tc for Tg, Tc in zip(T_base_tool, T_cam_board)]
    mean_t = np.mean([b[:3, 3] for b in boards], axis=0)
    dt = np.array([np.linalg.norm(b[:3, 3] - mean_t) for b in boards]) * 1000
    dr = np.array([angle_deg(boards[0][:3, :3].T @ b[:3, :3]) for b in boards])
    return X, {"views": len(boards), "board_spread_mm_rms": round(float(np.sqrt((dt ** 2).mean())), 3),
               "board_spread_mm_max": round(float(dt.max()), 3), "board_spread_deg_max": round(float(dr.max()), 3)}


def view_targets(board_centre: np.ndarray, n: int, rng: np.random.Generator, distance=(0.35, 0.55)) -> list[np.ndarray]:
    """``n`` camera poses (T_world_cam) looking at the board from around it: elevations
    50-80 deg, azimuths over 120 deg, rolls of +-40 deg (the rotations a calibration needs)."""
    out = []
    for k in range(n):
        el = np.radians(rng.uniform(50, 80))
        az = np.radians(180 + rng.uniform(-60, 60))
        eye = board_centre + rng.uniform(*distance) * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                                               np.sin(el)])
        T = look_at(eye, board_centre + rng.normal(0, 0.01, 3))
        roll = np.radians(rng.uniform(-40, 40))
        Rz = np.array([[np.cos(roll), -np.sin(roll), 0], [np.sin(roll), np.cos(roll), 0], [0, 0, 1]])
        T[:3, :3] = T[:3, :3] @ Rz
        out.append(T)
    return out


def write_hand_eye(robot_toml: Path, frame: str, T_frame_cam: np.ndarray, residuals: dict) -> None:
    """Put the result in the robot's TOML as its ``[hand_eye]`` table (replacing an older one)."""
    text = robot_toml.read_text()
    text = re.sub(r"\n\[hand_eye\][^\n]*\n(?:(?!\n\[).)*", "", text, flags=re.S).rstrip() + "\n"
    rows = ", ".join("[" + ", ".join(f"{v:.6f}" for v in r) + "]" for r in T_frame_cam)
    res = "\n".join(f"{k} = {v}" for k, v in residuals.items())
    text += (f"\n[hand_eye]  # graspapp calibrate hand-eye: the camera's optical frame in '{frame}'\n"
             f'frame = "{frame}"\nT = [{rows}]\n{res}\n')
    tmp = robot_toml.with_name(f".{robot_toml.name}.tmp")
    tmp.write_text(text)
    tmp.replace(robot_toml)


def sim_views(robot_name: str, board, n: int, seed: int = 0, board_xy=(0.45, 0.25)):
    """Calibration views in the simulated cell: the board rendered lying on the table, the
    arm at IK solutions of ``view_targets``. Returns (T_base_tool list, T_cam_board list,
    the URDF's true T_tool_cam)."""
    import tempfile

    import pybullet as pb

    from graspapp.config import from_dict
    from graspapp.hardware.pybullet_sim import PyBulletHardware
    from graspapp.hardware.safety import SafetyLimits
    from graspapp.motion.collision import Mode
    from graspapp.pipeline import Pipeline, PipelineConfig
    from graspapp.sim.scene import Workcell

    pipe = Pipeline(from_dict(PipelineConfig, {"robot": robot_name, "generator": {"name": "antipodal"}}))
    robot, kin = pipe.robot, pipe.kin
    cols, rows = board.getChessboardSize()
    sq = board.getSquareLength()
    px = 200
    img = board.generateImage((cols * px, rows * px), marginSize=0)
    img = cv2.copyMakeBorder(img, px // 2, px // 2, px // 2, px // 2, cv2.BORDER_CONSTANT, value=255)
    W, H = (cols + 1) * sq, (rows + 1) * sq
    cell = Workcell(robot)
    try:
        pipe.add_workcell_boxes(cell.boxes)
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            cv2.imwrite(str(tmp / "board.png"), img)
            (tmp / "board.obj").write_text(f"mtllib board.mtl\nv 0 0 0\nv {W} 0 0\nv {W} {-H} 0\nv 0 {-H} 0\n"
                                           "vt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nvn 0 0 1\nusemtl m\n"
                                           "f 1/1/1 4/4/1 3/3/1\nf 1/1/1 3/3/1 2/2/1\n")
            (tmp / "board.mtl").write_text("newmtl m\nmap_Kd board.png\n")
            origin = np.array([board_xy[0] - W / 2, board_xy[1] + H / 2, 0.001])
            vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(tmp / "board.obj"), **cell.kw)
            body = pb.createMultiBody(0, -1, vis, origin.tolist(), **cell.kw)
            pb.changeVisualShape(body, -1, textureUniqueId=pb.loadTexture(str(tmp / "board.png"), **cell.kw),
                                 **cell.kw)
        hw = PyBulletHardware(cell, SafetyLimits.for_robot(robot, kin, boxes=cell.boxes))
        rng = np.random.default_rng(seed)
        centre = np.array([*board_xy, 0.0])
        tools, boards, q = [], [], robot.home
        for T_world_cam in view_targets(centre, 4 * n, rng):
            if len(boards) == n:
                break
            qk = kin.ik(T_world_cam, robot.camera_frame, q, rng=rng, restarts=6,
                        accept=lambda x: pipe.world.is_valid(x, Mode.TRANSIT))
            if qk is None:
                continue
            hw.arm.reset(qk)
            frame = hw.camera.capture()
            T_cb = board_pose(frame.rgb, frame.intrinsics.K, board)
            if T_cb is None:
                continue
            tools.append(kin.fk(qk, robot.tool_frame))
            boards.append(T_cb)
            q = qk
        truth = invert(kin.fk(q, robot.tool_frame)) @ kin.fk(q, robot.camera_frame)
    finally:
        cell.close()
    return tools, boards, truth
