"""Plan a complete pick: pre-grasp, straight approach, lift, transfer into the bin.

Grasps are tried in ranked order; the first with a complete valid plan wins (the paper's
rule). Every grasp is tried in both of its symmetric forms (rotated pi about the approach
axis), and the one nearer the current wrist configuration is preferred.

The place keeps the object as it was grasped, turned only about the vertical (24 turns).
Of the turns whose footprint (the observed cloud extruded down to the support, as carried
in the hand) fits inside the bin's walls, the ones that keep ``place_margin`` from them come
first, the others by how much less. The footprint is centred on the bin and lowered
straight down, from ``place_clearance`` above the walls to ``place_clearance`` above the
floor. An object that fits at no turn, or whose turns cannot be reached, is dropped as
before: the gripper pointing down with its grasp centre at ``place_position``, turned about
the vertical so that the object overhangs the walls least (from there a long object falls
in tilted; released just above the walls, it lies across them).

Example::

    planner = PickPlanner(kin, world, PlannerConfig())
    outcome = planner.plan(q_now, grasps_world, cloud_world, place_position, support_z, seed=0)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from graspapp.geometry.gripper import PAD_OVERLAP, gripper_regions, pads_covered, pads_overlap, points_in_grasp_frames
from graspapp.geometry.se3 import make_pose, rot_z
from graspapp.motion.collision import CollisionWorld, Mode, extrude_down
from graspapp.motion.kinematics import Kinematics
from graspapp.motion.planning import plan_rrt_connect, segment_valid
from graspapp.motion.timing import time_parameterize
from graspapp.types import GraspSet, JointTrajectory


@dataclass(frozen=True)
class PlannerConfig:
    pregrasp_offset: float = 0.10   # m back along the gripper z axis
    lift_height: float = 0.15       # m straight up after closing
    cartesian_step: float = 0.01    # m between IK waypoints on straight lines
    max_grasps: int = 100           # grasps tried before giving up
    time_budget: float = 20.0       # s for the whole search
    rrt_timeout: float = 1.0        # s per RRTConnect query
    ik_restarts: int = 6
    dt: float = 0.004               # s, trajectory sample time
    max_joint_step: float = 0.15    # rad between consecutive straight-line waypoints
    max_backoff: float = 0.02       # m a grasp may be made shallower to clear the workcell
    place_clearance: float = 0.03   # m between the carried object and the bin's walls' top / its floor
    place_margin: float = 0.015     # m from the bin's walls: the turns of the footprint that keep it go first
    backoff_overlap: float = 0.01   # m: the most of each finger pad a grasp backed off must still cover
    support_margin: float = 0.005   # m the fingers keep from the support on the approach and while
                                    # carrying (every other pair keeps the collision world's 5 mm)
    flat_objects: bool = True       # an object too low to cover the pads as a backed-off grasp must, with the
                                    # fingertips support_margin up (its top under support_margin plus that cover):
    flat_margin: float = 0.001      # m the fingers keep from the support instead,
    flat_cover: float = 0.005       # m of each pad a grasp on it must cover instead, backed off in 1 mm steps
    speed: float = 1.0              # cap on the robot file's velocity and acceleration scales, as a fraction
                                    # of the limits (graspapp pick: 0.1 on a real arm)

    def __post_init__(self):
        from graspapp.errors import ConfigError
        if not 0.0 < self.speed <= 1.0:
            raise ConfigError(f"planner.speed must be in (0, 1] (a fraction of the joint limits), got {self.speed}")
        if not 0.0 <= self.support_margin <= 0.05:
            raise ConfigError(f"planner.support_margin is metres from the support, 0 to 0.05, got {self.support_margin}")
        if not 0.0 < self.flat_cover <= 0.05:
            raise ConfigError(f"planner.flat_cover is metres of each pad, above 0 and at most 0.05, got {self.flat_cover}")
        if not 0.0 <= self.flat_margin <= self.support_margin:
            raise ConfigError(f"planner.flat_margin is metres from the support, 0 to planner.support_margin "
                              f"({self.support_margin}), got {self.flat_margin}")


@dataclass(frozen=True)
class PickPlan:
    grasp_index: int                # index into the ranked GraspSet
    T_world_grasp: np.ndarray       # (4, 4) gripper base pose actually used (tool frame)
    width: float
    to_pregrasp: JointTrajectory
    approach: JointTrajectory
    lift: JointTrajectory
    transfer: JointTrajectory


@dataclass
class PlanOutcome:
    plan: PickPlan | None
    tried: int = 0
    failures: dict[str, int] = field(default_factory=dict)   # per-grasp reasons
    seconds: float = 0.0

    @property
    def reason(self) -> str:
        """The trial-level failure reason when no plan was found: "no IK" when no grasp
        had a collision-free IK solution although its gripper pose was clear, else "no
        collision-free plan" (the gripper itself hits the workcell, or paths failed)."""
        if self.tried == 0:
            return "no grasps"
        if self.failures.get("no IK", 0) > 0 and self.failures.get("no IK", 0) + self.failures.get(
                "gripper hits workcell", 0) == self.tried:
            return "no IK"
        return "no collision-free plan"


class PickPlanner:
    def __init__(self, kin: Kinematics, world: CollisionWorld, cfg: PlannerConfig = PlannerConfig()):
        self.kin, self.world, self.cfg = kin, world, cfg
        self.robot = kin.robot
        self._flat = False   # this plan's object is flat (flat_object)
        r = self.robot
        self.vmax = r.velocity_limits * min(r.velocity_scale, cfg.speed)
        self.amax = r.acceleration_limits * min(r.acceleration_scale, cfg.speed)
        self.jmax = r.jerk_limits * r.jerk_scale

    # -- building blocks ------------------------------------------------------------------
    def valid(self, mode: Mode):
        return lambda q: self.world.is_valid(q, mode)

    def ik(self, T: np.ndarray, seed: np.ndarray, mode: Mode, rng, restarts: int | None = None):
        return self.kin.ik(T, self.robot.tool_frame, seed, rng=rng,
                           restarts=self.cfg.ik_restarts if restarts is None else restarts,
                           accept=self.valid(mode))

    def cartesian_line(self, q0: np.ndarray, T0: np.ndarray, T1: np.ndarray, mode: Mode, rng) -> np.ndarray | None:
        """Joint waypoints moving the tool on the straight line T0 -> T1 (same orientation)."""
        dist = np.linalg.norm(T1[:3, 3] - T0[:3, 3])
        n = max(2, int(np.ceil(dist / self.cfg.cartesian_step)))
        path = [q0]
        for k in range(1, n + 1):
            T = T0.copy()
            T[:3, 3] = T0[:3, 3] + (T1[:3, 3] - T0[:3, 3]) * (k / n)
            q = self.kin.ik(T, self.robot.tool_frame, path[-1], rng=rng, restarts=0)
            if q is None or np.abs(q - path[-1]).max() > self.cfg.max_joint_step:
                return None
            if not segment_valid(path[-1], q, self.valid(mode)):
                return None
            path.append(q)
        return np.array(path)

    def time(self, path: np.ndarray) -> JointTrajectory:
        return time_parameterize(path, self.vmax, self.amax, self.jmax, dt=self.cfg.dt,
                                 joint_names=self.robot.arm_joints)

    def retime_from(self, q_now: np.ndarray, traj: JointTrajectory) -> JointTrajectory:
        """``traj``'s path (a straight line, sampled) started from ``q_now`` instead (the arm
        was pushed a little, e.g. by the closing fingers), ending where it ended, timed under
        the same limits. A joint pushed a hair past its limit starts from the limit."""
        path = traj.positions[:: max(1, len(traj.positions) // 20)]
        q_now = np.clip(q_now, self.kin.lower, self.kin.upper)
        return self.time(np.vstack([q_now, path[1:], traj.positions[-1:]]))

    def path(self, q_start, q_goal, mode: Mode, seed: int) -> np.ndarray | None:
        return plan_rrt_connect(q_start, q_goal, self.valid(mode), self.kin.sample_lower, self.kin.sample_upper,
                                seed=seed, timeout=self.cfg.rrt_timeout)

    def move(self, q_start, q_goal, mode: Mode, seed: int) -> JointTrajectory | None:
        path = self.path(q_start, q_goal, mode, seed)
        return None if path is None else self.time(path)

    def place_poses(self, T_grasp: np.ndarray, carried_local: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(T_above, T_release) tool poses (world) that put the ``carried_local`` points (N, 3,
        tool frame of the grasp ``T_grasp``) into the bin: the grasp's orientation turned about the
        vertical, at each of the 24 turns where the footprint fits inside the walls, centred
        on the bin; those that keep ``place_margin`` from the walls first, then by how much
        less. T_above holds the object ``place_clearance`` above the walls, T_release above
        the floor. Empty when it fits at no turn."""
        cfg = self.cfg
        lo, hi, floor, wall = self.robot.workcell.bin_inside
        options = []
        for yaw in np.linspace(0, 2 * np.pi, 24, endpoint=False):     # in order: ties keep it (a stable sort)
            R = rot_z(yaw) @ T_grasp[:3, :3]
            p = carried_local @ R.T                                    # about the tool, world axes
            pmin, pmax = p.min(0), p.max(0)
            spare = (hi - lo) - (pmax[:2] - pmin[:2])
            if spare.min() < 0:
                continue
            xy = (lo + hi) / 2 - (pmin[:2] + pmax[:2]) / 2
            above = make_pose(R, [*xy, wall + cfg.place_clearance - pmin[2]])
            release = make_pose(R, [*xy, floor + cfg.place_clearance - pmin[2]])
            options.append((float(np.maximum(2 * cfg.place_margin - spare, 0).max()), above, release))
        return [(a, r) for _, a, r in sorted(options, key=lambda o: o[0])]

    def transfer(self, q_lift: np.ndarray, T_grasp: np.ndarray, carried: np.ndarray, place_position: np.ndarray,
                 rng, seed: int) -> JointTrajectory | None:
        """From the lift's end into the bin (the attached object set): a collision-free path
        to a place pose of ``place_poses`` and straight down to its release, else to the
        gripper pointing down at ``place_position``."""
        local = points_in_grasp_frames(T_grasp[None], carried)[0]     # tool frame
        for T_above, T_release in self.place_poses(T_grasp, local):
            q_above = self.ik(T_above, q_lift, Mode.CARRY, rng, restarts=2)
            if q_above is None:
                continue
            down = self.cartesian_line(q_above, T_above, T_release, Mode.CARRY, rng)
            path = None if down is None else self.path(q_lift, q_above, Mode.CARRY, seed)
            if path is not None:
                return self.time(np.vstack([path, down[1:]]))
        q_place = self.place_configuration(place_position, q_lift, rng, local)
        if q_place is None or not self.world.is_valid(q_place, Mode.CARRY):
            return None
        return self.move(q_lift, q_place, Mode.CARRY, seed)

    def place_configuration(self, place_position: np.ndarray, seed_q: np.ndarray, rng,
                            carried_local: np.ndarray | None = None) -> np.ndarray | None:
        """Gripper pointing down with its grasp centre at ``place_position``: of the 8 yaws,
        those where the ``carried_local`` points (tool frame) overhang the bin's walls least
        (to the centimetre) first, then the one nearest ``seed_q``."""
        lo, hi, _, _ = self.robot.workcell.bin_inside
        best, best_key = None, None
        for yaw in np.linspace(0, 2 * np.pi, 8, endpoint=False):
            R = np.diag([1.0, -1.0, -1.0]) @ rot_z(yaw)
            T = make_pose(R, place_position - R[:, 2] * self.robot.gripper.grasp_depth)
            q = self.kin.ik(T, self.robot.tool_frame, seed_q, rng=rng, restarts=2)
            if q is None:
                continue
            overhang = 0.0 if carried_local is None else np.max(np.ptp((carried_local @ R.T)[:, :2], 0) - (hi - lo))
            key = (round(max(float(overhang), 0.0), 2), float(np.abs(q - seed_q).sum()))
            if best_key is None or key < best_key:
                best, best_key = q, key
        return best

    def flat_object(self, object_points: np.ndarray, support_z: float) -> bool:
        """Whether ``flat_objects`` applies: the object's top (world z of ``object_points``)
        lies less than ``support_margin`` plus the pad cover a backed-off grasp must keep
        (``backoff_overlap``, at most half the pad) above the support, so that no grasp
        could keep both. Its fingertips then keep ``flat_margin`` from the support
        (``set_object_height``), and ``_feasible_grasp_pose`` asks ``flat_cover`` of each pad."""
        cfg = self.cfg
        cover = min(cfg.backoff_overlap, self.robot.gripper.pad_length / 2)
        return cfg.flat_objects and float(np.max(object_points[:, 2])) - support_z < cfg.support_margin + cover

    def set_object_height(self, object_points: np.ndarray, support_z: float) -> None:
        """The fingers' margin from the support and the backoff rule for this object (``flat_object``)."""
        self._flat = self.flat_object(object_points, support_z)
        self.world.set_support_margin(self.cfg.flat_margin if self._flat else self.cfg.support_margin)

    def _feasible_grasp_pose(self, T_grasp: np.ndarray, object_points: np.ndarray) -> np.ndarray | None:
        """The grasp, backed off along its approach axis by up to ``max_backoff`` if the
        gripper, open or closed on the object, would otherwise touch the workcell (fingertips
        into the support, or a finger closing into its side under an overhang) and the
        object still fills the finger pads there: across (``pads_covered``), from each pad's
        end over half the pad and 40 % of it (``pads_overlap``), or over ``backoff_overlap``
        where that is less; else None. The cap is for long pads (the UR10e gripper's 30 mm):
        an object lying flat no longer fills half of one once the fingertips clear the
        support (the Franka hand's 18 mm pads are under it). On a flat object
        (``flat_object``): over ``flat_cover``, in 1 mm steps."""
        cfg = self.cfg
        g = self.robot.gripper
        cover = cfg.flat_cover if self._flat else cfg.backoff_overlap
        overlap = min(PAD_OVERLAP, cover / g.pad_length)
        for back in np.arange(0.0, cfg.max_backoff + 1e-9, 0.001 if self._flat else 0.005):
            T = T_grasp @ make_pose(t=[0.0, 0.0, -back])
            local = points_in_grasp_frames(T[None], object_points)
            _, closing = gripper_regions(local, g, g.max_width)
            if back > 0 and not (pads_covered(local, closing, g, reach=cover)
                                 & pads_overlap(local, closing, g, overlap))[0]:
                return None
            # the fingers close to where the object between them stops them, centred on it
            between = local[0, closing[0], 0]
            shut = float(np.ptp(between)) if len(between) else 0.0
            T_pre = T @ make_pose(t=[0.0, 0.0, -cfg.pregrasp_offset])
            if (self.world.tool_pose_valid(T, Mode.APPROACH) and self.world.tool_pose_valid(T_pre)
                    and self.world.tool_pose_valid(T, Mode.APPROACH, width=shut)):
                return T
        return None

    # -- the search -----------------------------------------------------------------------
    def plan(self, q_start: np.ndarray, grasps: GraspSet, object_points: np.ndarray, place_position: np.ndarray,
             support_z: float, *, seed: int) -> PlanOutcome:
        """Walk the ranked ``grasps`` (world frame, robot's gripper) and return the first
        complete plan. ``object_points`` (N, 3) world: the observed cloud."""
        cfg = self.cfg
        t0 = time.perf_counter()
        rng = np.random.default_rng(seed)
        out = PlanOutcome(plan=None)
        self.world.detach_object()
        self.set_object_height(object_points, support_z)
        carried = extrude_down(np.asarray(object_points, float), support_z)   # the object down to the support
        self.world.set_object(carried)
        for i in range(min(len(grasps), cfg.max_grasps)):
            if time.perf_counter() - t0 > cfg.time_budget:
                break
            out.tried += 1
            reason, plan = self._try(i, grasps, q_start, object_points, carried, place_position, rng, seed)
            if plan is not None:
                out.plan = plan
                break
            out.failures[reason] = out.failures.get(reason, 0) + 1
        self.world.detach_object()
        out.seconds = time.perf_counter() - t0
        return out

    def _try(self, i, grasps, q_start, object_points, carried, place_position, rng, seed):
        cfg = self.cfg
        candidates = []
        gripper_free = False
        for flip in (0.0, np.pi):
            T_grasp = self._feasible_grasp_pose(grasps.poses[i] @ make_pose(rot_z(flip)), object_points)
            if T_grasp is None:
                continue  # the gripper itself would hit the workcell: no arm can help
            gripper_free = True
            q_grasp = self.ik(T_grasp, q_start, Mode.APPROACH, rng)
            if q_grasp is not None:
                candidates.append((np.abs(q_grasp - q_start).sum(), flip, T_grasp, q_grasp))
        if not candidates:
            return ("no IK" if gripper_free else "gripper hits workcell"), None
        reason = "no IK"
        for _, _, T_grasp, q_grasp in sorted(candidates, key=lambda c: c[0]):
            T_pre = T_grasp @ make_pose(t=[0.0, 0.0, -cfg.pregrasp_offset])
            q_pre = self.ik(T_pre, q_grasp, Mode.TRANSIT, rng)
            if q_pre is None:
                continue
            reason = "no collision-free plan"
            approach = self.cartesian_line(q_pre, T_pre, T_grasp, Mode.APPROACH, rng)
            if approach is None:
                continue
            q_grasp = approach[-1]
            T_lift = make_pose(t=[0.0, 0.0, cfg.lift_height]) @ T_grasp
            self.world.attach_object(object_points, T_grasp)
            try:
                lift = self.cartesian_line(q_grasp, T_grasp, T_lift, Mode.CARRY, rng)
                if lift is None:
                    continue
                transfer = self.transfer(lift[-1], T_grasp, carried, place_position, rng, seed + i)
            finally:
                self.world.detach_object()
            if transfer is None:
                continue
            to_pre = self.move(q_start, q_pre, Mode.TRANSIT, seed + 1000 + i)
            if to_pre is None:
                continue
            return "ok", PickPlan(i, T_grasp, float(grasps.widths[i]), to_pre, self.time(approach),
                                  self.time(lift), transfer)
        return reason, None
