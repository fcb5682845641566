"""``graspapp calibrate hand-eye``: where the eye-in-hand camera sits on the tool.

    graspapp calibrate hand-eye --robot fr3 --sim [--views 12] [--board 7x5:0.03:0.022] [--write]
    graspapp calibrate hand-eye --robot fr3 --host FCI_IP --camera realsense --board-xy 0.45,0.25
                                [--taught] [--speed 0.1] [--write]

``--sim`` renders the board in the simulated cell (the URDF's mount is the truth, and the
errors against it are printed). On a real arm the poses are computed around the board at
``--board-xy`` (it lies on the table, metres in the robot base frame) and every motion goes
through the safety layer, or ``--taught``: you move the arm by hand (Desk's guiding mode)
and press Enter at each pose. ``--write`` puts the result and its residuals in the robot's
TOML (``[hand_eye]``), which ``graspapp pick`` then uses for the camera pose.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from graspapp.cli.pick import add_hardware_args
from graspapp.errors import InputError
from graspapp.hardware.safety import REAL_HARDWARE_SPEED


def add_parser(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrations: hand-eye (eye-in-hand camera, ChArUco board)")
    csub = p.add_subparsers(dest="calibration", required=True)
    q = csub.add_parser("hand-eye", help="the camera's pose on the tool from views of a ChArUco board")
    q.add_argument("--robot", default="fr3")
    q.add_argument("--board", default="7x5:0.03:0.022", help="COLSxROWS:SQUARE_M:MARKER_M (DICT_5X5_100)")
    q.add_argument("--views", type=int, default=12)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--sim", action="store_true", help="in the simulated cell, against the URDF's true mount")
    add_hardware_args(q, host_required=False)  # --hardware, --host (a real arm), --no-realtime, --power-on
    q.add_argument("--camera", default="realsense", help="as graspapp pick --camera")
    q.add_argument("--board-xy", default="0.45,0.25", help="where the board lies on the table (m, base frame)")
    q.add_argument("--taught", action="store_true", help="move the arm by hand to each view, Enter to capture")
    q.add_argument("--speed", type=float, default=REAL_HARDWARE_SPEED)
    q.add_argument("--write", action="store_true", help="write the result into the robot's TOML ([hand_eye])")
    q.set_defaults(func=run)


def _real_views(args, board, board_xy):
    """Views on a real arm: computed around the board (planned, safety-checked) or taught."""
    from graspapp.calibration import board_pose, view_targets
    from graspapp.cli.pick import make_camera, make_hardware
    from graspapp.config import from_dict
    from graspapp.hardware.safety import SafetyLimits
    from graspapp.motion.collision import Mode
    from graspapp.pipeline import Pipeline, PipelineConfig
    from graspapp.robots import workcell_boxes

    pipe = Pipeline(from_dict(PipelineConfig, {"robot": args.robot, "generator": {"name": "antipodal"},
                                               "planner": {"speed": args.speed}}))
    robot, kin = pipe.robot, pipe.kin
    boxes = workcell_boxes(robot.workcell)
    pipe.add_workcell_boxes(boxes)
    safety = SafetyLimits.for_robot(robot, kin, boxes=boxes, speed=args.speed)
    tools, boards = [], []
    rng = np.random.default_rng(args.seed)
    with make_hardware(args, robot, safety) as hw:
        hw.camera = make_camera(args.camera, lambda: np.eye(4))   # the pose is what is being calibrated
        targets = iter(view_targets(np.array([*board_xy, 0.0]), 4 * args.views, rng))
        while len(boards) < args.views:
            if args.taught:
                input(f"view {len(boards) + 1}/{args.views}: move the arm so the board is in view, then Enter ")
            else:
                T = next(targets, None)
                if T is None:
                    break
                q = kin.ik(T, robot.camera_frame, hw.arm.read_joints(), rng=rng, restarts=6,
                           accept=lambda x: pipe.world.is_valid(x, Mode.TRANSIT))
                traj = None if q is None else pipe.planner.move(hw.arm.read_joints(), q, Mode.TRANSIT, args.seed)
                if traj is None or not hw.arm.execute(traj).ok:
                    continue
            frame = hw.camera.capture()
            T_cb = board_pose(frame.rgb, frame.intrinsics.K, board)
            if T_cb is None:
                print(f"board not seen in view {len(boards) + 1}; skipped", file=sys.stderr)
                continue
            tools.append(kin.fk(hw.arm.read_joints(), robot.tool_frame))
            boards.append(T_cb)
    return tools, boards, None


def run(args) -> int:
    from graspapp.calibration import angle_deg, charuco_board, sim_views, solve_hand_eye, write_hand_eye
    from graspapp.robots import load_robot, robots_dir

    board = charuco_board(args.board)
    try:
        board_xy = tuple(float(v) for v in args.board_xy.split(","))
        assert len(board_xy) == 2
    except (ValueError, AssertionError):
        raise InputError(f"--board-xy '{args.board_xy}' must be X,Y in metres") from None
    if args.views < 4:
        raise InputError(f"--views must be 4 or more, got {args.views}")
    if args.sim:
        tools, boards, truth = sim_views(args.robot, board, args.views, args.seed, board_xy)
    elif args.host:
        tools, boards, truth = _real_views(args, board, board_xy)
    else:
        raise InputError("give --sim (the simulated cell) or --host (a real arm)")
    X, residuals = solve_hand_eye(tools, boards)
    robot = load_robot(args.robot)
    print(f"T_{robot.tool_frame}_camera =\n{np.array2string(X, precision=5, suppress_small=True)}")
    print("residuals: " + json.dumps(residuals))
    if truth is not None:
        print(f"against the simulated mount: rotation {angle_deg(truth[:3, :3].T @ X[:3, :3]):.3f} deg, "
              f"translation {np.linalg.norm(truth[:3, 3] - X[:3, 3]) * 1000:.2f} mm")
    if args.write:
        path = robots_dir() / f"{args.robot}.toml"
        write_hand_eye(path, robot.tool_frame, X, residuals)
        print(f"written to {path} [hand_eye]")
    return 0
