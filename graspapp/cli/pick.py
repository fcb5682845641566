"""``graspapp pick``: the pick pipeline on a real arm (or a simulator speaking its protocol).

    graspapp pick --robot fr3 --hardware franky --host ROBOT_IP --camera folder:CAPTURES
                  [--dry-run] [--speed 0.1] [--yes] [--trials K] [--object NAME] [--out DIR]
                  [--mask FILE] [--no-realtime]
    graspapp pick --robot ur10e --hardware ur_rtde --host ROBOT_IP --camera realsense [--power-on]

``--camera`` is ``folder:DIR``, ``realsense``, ``realsense:RECORDING.db3`` (offline) or
``realsense:serial=SN``. Connects (a state read first: nothing moves without it), moves to the observation pose,
captures, masks (the capture's own mask, ``--mask``, or the tabletop segmenter), perceives,
generates, ranks and plans; writes the preview (``<object>_s<seed>_view.png`` with the chosen
grasp, ``_plan.png`` the joint path), asks for confirmation unless ``--yes``, then executes
pre-grasp, approach, close with force, lift, place, and reports one outcome per attempt in
``trials.jsonl`` / ``summary.json`` like ``graspapp trial``. ``--dry-run`` plans and previews
but sends no motion command. ``--speed`` caps velocities and accelerations (default 10 % of
the limits); the safety layer refuses anything faster before it moves.
"""

from __future__ import annotations

import sys
from pathlib import Path

from graspapp.cli.common import Progress, add_config_args, config_toml, new_run_dir, pipeline_config
from graspapp.errors import InputError
from graspapp.hardware.safety import REAL_HARDWARE_SPEED

HARDWARE = {"franky": "fr3", "ur_rtde": "ur10e"}  # driver -> the robot it drives


def add_parser(sub) -> None:
    p = sub.add_parser("pick", help="pick with a real arm (FR3 on franky, UR10e on ur_rtde) or a protocol simulator")
    p.add_argument("--robot", help="fr3 or ur10e (default: config, fr3)")
    add_hardware_args(p)
    p.add_argument("--camera", required=True, metavar="SPEC",
                   help="folder:DIR (captures: depth.png, intrinsics.json, ...), realsense (live), "
                        "realsense:RECORDING.db3 (played back), realsense:serial=SN")
    p.add_argument("--mask", type=Path, help="an object mask image for the capture (default: the tabletop segmenter)")
    p.add_argument("--dry-run", action="store_true", help="plan and preview only: no motion command is sent")
    p.add_argument("--speed", type=float, default=REAL_HARDWARE_SPEED,
                   help=f"velocity and acceleration cap, a fraction of the limits (default {REAL_HARDWARE_SPEED})")
    p.add_argument("--yes", action="store_true", help="execute without asking for confirmation")
    p.add_argument("--generator", help="grasp generator backend, alone: no fallback (default: config, graspldm "
                   "with the antipodal fallback)")
    p.add_argument("--ranker", help="grasp ranker (default: config, analytic)")
    p.add_argument("--object", default="object", help="a name for the object, for the report")
    p.add_argument("--trials", type=int, default=1, help="attempts")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="output folder (default: out/pick-<time>)")
    add_config_args(p)
    p.set_defaults(func=run)


def add_hardware_args(p, host_required: bool = True) -> None:
    p.add_argument("--hardware", choices=list(HARDWARE), default=None,
                   help="the arm's driver (default: franky for the fr3, ur_rtde for the ur10e)")
    p.add_argument("--host", required=host_required,
                   help="the robot's address (FCI IP for the FR3, controller IP for the UR10e)")
    p.add_argument("--no-realtime", action="store_true",
                   help="FR3: ignore libfranka's real-time kernel check (simulators only; a real arm needs PREEMPT_RT)")
    p.add_argument("--power-on", action="store_true",
                   help="UR10e: power on and release the brakes through the dashboard when the robot is off")


def make_hardware(args, robot, safety):
    """The adapter for ``--hardware`` (or the robot's own driver), not yet connected."""
    driver = args.hardware or next(d for d, r in HARDWARE.items() if r == robot.name)
    if HARDWARE[driver] != robot.name:
        raise InputError(f"--hardware {driver} drives the {HARDWARE[driver]}; --robot is {robot.name}")
    if driver == "franky":
        from graspapp.hardware.franka import FrankaHardware

        return FrankaHardware(args.host, safety, None, realtime=not args.no_realtime, joint_names=robot.arm_joints,
                              max_width=robot.gripper.max_width)
    from graspapp.hardware.ur import URHardware

    return URHardware(args.host, safety, None, joint_names=robot.arm_joints, max_width=robot.gripper.max_width,
                      power_on=args.power_on)


def make_camera(spec: str, pose_source):
    """folder:DIR, realsense (live), realsense:RECORDING.db3 (played back) or realsense:serial=SN."""
    from graspapp.hardware.cameras import FolderCamera
    from graspapp.hardware.realsense import RealSenseCamera

    kind, _, arg = spec.partition(":")
    if kind == "folder" and arg:
        return FolderCamera(Path(arg), pose_source)
    if kind == "realsense":
        if arg.startswith("serial="):
            return RealSenseCamera(pose_source, serial=arg.removeprefix("serial="))
        return RealSenseCamera(pose_source, recording=Path(arg) if arg else None)
    raise InputError(f"--camera '{spec}': use folder:DIR, realsense, realsense:RECORDING.db3 or realsense:serial=SN")


def camera_pose(pipe, q):
    """T_world_cam at joints ``q``: the calibrated hand-eye transform when the robot file has
    one (``graspapp calibrate hand-eye --write``), else the URDF's nominal camera mount."""
    he = pipe.robot.hand_eye
    if he is None:
        return pipe.kin.fk(q, pipe.robot.camera_frame)
    return pipe.kin.fk(q, he.frame) @ he.T_frame_cam


def run(args) -> int:
    from graspapp.execution.cell import pick_attempt
    from graspapp.execution.runlog import RunLog
    from graspapp.cli.trial import result_config
    from graspapp.hardware.cameras import read_mask
    from graspapp.hardware.safety import SafetyLimits
    from graspapp.pipeline import Pipeline
    from graspapp.robots import workcell_boxes

    if not 0 < args.speed <= 1:
        raise InputError(f"--speed must be in (0, 1] (a fraction of the limits), got {args.speed}")
    if args.trials < 1:
        raise InputError(f"--trials must be >= 1, got {args.trials}")
    cfg = pipeline_config(args, robot=args.robot, **{"planner.speed": args.speed, "generator.name": args.generator,
                                                     "ranking.name": args.ranker})
    pipe = Pipeline(cfg)
    robot = pipe.robot
    boxes = workcell_boxes(robot.workcell)
    pipe.add_workcell_boxes(boxes)
    safety = SafetyLimits.for_robot(robot, pipe.kin, boxes=boxes, speed=args.speed)
    out = args.out or new_run_dir("pick")
    pipe.warm_up()  # the model's first call (seconds) before the robot waits on it
    hw = make_hardware(args, robot, safety)
    log = RunLog(out, result_config(cfg) | {"hardware": type(hw).__name__, "dry_run": args.dry_run}, config_toml(cfg))

    def confirm(plan) -> bool:
        if args.yes:
            return True
        print(f"plan ready: grasp rank {plan.grasp_index}, width {plan.width * 1000:.0f} mm; preview in {out}/",
              file=sys.stderr)
        return input("execute this pick? [y/N] ").strip().lower() in ("y", "yes")

    def mask_source(frame, camera):
        return read_mask(args.mask) if args.mask else getattr(camera, "mask", None)

    progress = Progress(args.trials, "pick")
    records = []
    with hw:
        hw.camera = make_camera(args.camera, lambda: camera_pose(pipe, hw.arm.read_joints()))
        for k in range(args.trials):
            seed = args.seed + k
            r = pick_attempt(pipe, hw, seed=seed, object_name=args.object, out_dir=out, dry_run=args.dry_run,
                             confirm=confirm, mask_source=mask_source)
            log.append(r)
            records.append(r)
            progress.step(f"{args.object} attempt {seed}: "
                          f"{'planned (dry run)' if args.dry_run and not r['failure_reason'] else 'success' if r['success'] else r['failure_reason']}")
            if r["failure_reason"] in ("reflex", "protective stop"):
                hw.arm.recover()
            elif r["failure_reason"] == "connection lost" and k + 1 < args.trials:
                hw.reconnect()  # a HardwareError here ends the run with its one line
    summary = log.write_summary(records)
    print(f"{summary['successes']}/{summary['trials']} successful; failures: {summary['failures_by_reason'] or 'none'}; "
          f"report in {out}/")
    return 0
