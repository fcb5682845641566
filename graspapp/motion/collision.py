"""Collision checking of the arm against itself and the workcell with Pinocchio + coal.

Self-collision pairs come from the robot's SRDF (plus adjacent links). Obstacles are boxes
and convex hulls in the world frame; an object can be attached to the gripper for the
lift and transfer. What is checked against what is chosen per motion phase by ``Mode``.

Example::

    world = CollisionWorld(kin)
    world.add_box("table", T_world_table, (2.0, 2.0, 0.05))
    world.set_object(cloud_world_points)
    world.is_valid(q, Mode.TRANSIT)
"""

from __future__ import annotations

import enum

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

from graspapp.errors import InputError
from graspapp.motion.kinematics import Kinematics


class Mode(enum.Enum):
    """Which pairs are checked.

    TRANSIT: robot vs itself, the workcell and the observed object.
    APPROACH: as TRANSIT, but the fingers may enter the object's hull (the grasp's own
      clearance is checked against the cloud by the ranking filters).
    CARRY: the attached object rides with the gripper: robot and object vs the workcell;
      the support the object rests on is ignored for the object (it starts in contact).
    """

    TRANSIT = "transit"
    APPROACH = "approach"
    CARRY = "carry"


_OBJECT, _ATTACHED = "object", "attached"


def extrude_down(points: np.ndarray, z: float) -> np.ndarray:
    """The points (N, 3) and their copies dropped to height ``z`` (2N, 3): a cloud seen from
    above with its unseen underside down to the support it rests on."""
    return np.vstack([points, np.c_[points[:, :2], np.full(len(points), z)]])


def convex_from_points(points: np.ndarray):
    """coal convex hull of (N, 3) points (N >= 4, not coplanar)."""
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError) as e:
        raise InputError(f"cannot build a convex hull of {len(points)} points: {e}") from None
    verts = coal.StdVec_Vec3s()
    for p in np.asarray(points, dtype=np.float64)[hull.vertices]:
        verts.append(p)
    return coal.Convex.convexHull(verts, False, "")


class CollisionWorld:
    def __init__(self, kin: Kinematics, margin: float = 0.005, support_margin: float | None = None):
        """``margin`` (m): the clearance every checked pair must keep; ``support_margin``
        (default ``margin``): the fingers' from the support in APPROACH and CARRY, where a
        grasp on a flat object closes with its fingertips just above the support."""
        self.kin = kin
        self.model = kin.model
        self.geom = kin.geom_model.copy()
        self.margin = margin
        self.support_margin = margin if support_margin is None else support_margin
        self._robot_geoms = list(range(len(self.geom.geometryObjects)))
        self._link_of = {i: self.model.frames[g.parentFrame].name for i, g in enumerate(self.geom.geometryObjects)}
        tool_joint = self.model.frames[kin.frame_id(kin.robot.tool_frame)].parentJoint
        # Gripper = hand/gripper body and fingers on the last joint; fingers may enter the
        # object's hull on the approach, the hand may not.
        on_tool = [i for i, g in enumerate(self.geom.geometryObjects) if g.parentJoint == tool_joint]
        self.finger_geoms = {i for i in on_tool if "finger" in self._link_of[i]}
        self.gripper_geoms = self.finger_geoms | {i for i in on_tool if any(
            k in self._link_of[i] for k in ("hand", "gripper"))}
        self._obstacles: dict[str, int] = {}
        self._support: str | None = None
        self._closing: dict[int, np.ndarray] | None = None
        self._build_self_pairs()
        self._data = None

    def _build_self_pairs(self):
        self.geom.addAllCollisionPairs()
        srdf = self.kin.robot.srdf_path
        if srdf.exists():
            pin.removeCollisionPairs(self.model, self.geom, str(srdf))
        # Always skip geometry pairs on the same or adjacent joints (touching by design).
        parent = {j: self.model.parents[j] for j in range(self.model.njoints)}
        for k in reversed(range(len(self.geom.collisionPairs))):
            cp = self.geom.collisionPairs[k]
            a, b = (self.geom.geometryObjects[i].parentJoint for i in (cp.first, cp.second))
            if a == b or parent[a] == b or parent[b] == a:
                self.geom.removeCollisionPair(cp)

    def _add(self, name: str, shape, placement: np.ndarray, joint: int = 0) -> int:
        if name in self._obstacles:
            self.geom.removeGeometryObject(name)
            self._reindex()
        obj = pin.GeometryObject(name, joint, pin.SE3(placement[:3, :3].copy(), placement[:3, 3].copy()), shape)
        gid = self.geom.addGeometryObject(obj)
        self._obstacles[name] = gid
        for r in self._robot_geoms:
            if joint != 0 or self.geom.geometryObjects[r].parentJoint != 0:  # the fixed base rests on the table
                self.geom.addCollisionPair(pin.CollisionPair(r, gid))
        if joint != 0:  # attached: against the other obstacles too
            for oid in self._obstacles.values():
                if oid != gid and self.geom.geometryObjects[oid].parentJoint == 0:
                    self.geom.addCollisionPair(pin.CollisionPair(oid, gid))
        self._data = None
        return gid

    def _reindex(self):
        self._obstacles = {g.name: i for i, g in enumerate(self.geom.geometryObjects) if i >= len(self._robot_geoms)}

    def add_box(self, name: str, T_world_box: np.ndarray, size, support: bool = False) -> None:
        """A static box of full extents ``size`` (3,) metres centred at T_world_box."""
        self._add(name, coal.Box(*map(float, size)), T_world_box)
        if support:
            self._support = name

    def set_object(self, points_world: np.ndarray, support_z: float | None = None) -> None:
        """The observed object as the convex hull of its cloud (N, 3), extruded down to the
        support top ``support_z`` to cover the unseen underside."""
        pts = np.asarray(points_world, dtype=float)
        self._add(_OBJECT, convex_from_points(pts if support_z is None else extrude_down(pts, support_z)), np.eye(4))

    def attach_object(self, points_world: np.ndarray, T_world_tool: np.ndarray) -> None:
        """Attach the object (its world points at grasp time) to the gripper for CARRY."""
        frame = self.model.frames[self.kin.frame_id(self.kin.robot.tool_frame)]
        joint = frame.parentJoint
        T_joint_tool = frame.placement.homogeneous
        T_world_joint = T_world_tool @ np.linalg.inv(T_joint_tool)
        pts_joint = (np.asarray(points_world) - T_world_joint[:3, 3]) @ T_world_joint[:3, :3]
        self._add(_ATTACHED, convex_from_points(pts_joint), np.eye(4), joint=joint)

    def detach_object(self) -> None:
        self._remove(_ATTACHED)

    def clear_object(self) -> None:
        """Forget the observed object (and a carried one): a new observation comes next."""
        self._remove(_ATTACHED)
        self._remove(_OBJECT)

    def set_support_margin(self, margin: float) -> None:
        """The fingers' clearance from the support in APPROACH and CARRY from now on (m)."""
        if margin != self.support_margin:
            self.support_margin = margin
            self._data = None

    def _remove(self, name: str) -> None:
        if name in self._obstacles:
            self.geom.removeGeometryObject(name)
            self._reindex()
            self._data = None

    def _pair_active(self, a: int, b: int, mode: Mode) -> bool:
        names = {i: self.geom.geometryObjects[i].name for i in (a, b)}
        obst = {i for i in (a, b) if i >= len(self._robot_geoms)}
        obst_names = {names[i] for i in obst}
        if _ATTACHED in obst_names:
            if mode is not Mode.CARRY:
                return False
            other = a if names[b] == _ATTACHED else b
            # the fingers hold it; it starts on the support; it replaces the observed object
            return other not in self.gripper_geoms and names[other] not in (_OBJECT, self._support)
        if _OBJECT in obst_names:
            if mode is Mode.CARRY:
                return False  # the object is now the attached one
            robot = a if b in obst else b
            return not (mode is Mode.APPROACH and robot in self.finger_geoms)
        return True

    def _prepare(self, mode: Mode):
        if self._data is None:
            self._data = {}
        if mode not in self._data:
            data = pin.GeometryData(self.geom)
            for k, cp in enumerate(self.geom.collisionPairs):
                if self._pair_active(cp.first, cp.second, mode):
                    data.activateCollisionPair(k)
                else:
                    data.deactivateCollisionPair(k)
            for cp, req in zip(self.geom.collisionPairs, data.collisionRequests):
                req.security_margin = self._margin(cp.first, cp.second, mode)
            self._data[mode] = data
        return self._data[mode]

    def _margin(self, a: int, b: int, mode: Mode) -> float:
        """The clearance geometries ``a`` and ``b`` must keep in ``mode``."""
        if mode is Mode.TRANSIT or self._obstacles.get(self._support) not in (a, b):
            return self.margin
        return self.support_margin if a in self.finger_geoms or b in self.finger_geoms else self.margin

    def _finger_closing(self) -> dict[int, np.ndarray]:
        """Per finger geometry: how far it moves (in its joint's frame) per metre its finger
        joint closes, read from a second model of the robot with the fingers locked elsewhere."""
        if self._closing is None:
            q = self.kin.finger_position
            other = 0.0 if q > 0 else self.kin.robot.gripper.max_width / 2
            shut = Kinematics(self.kin.robot, finger_position=other).geom_model.geometryObjects
            self._closing = {i: (shut[i].placement.translation - self.geom.geometryObjects[i].placement.translation)
                             / (q - other) for i in self.finger_geoms}
        return self._closing

    def tool_pose_valid(self, T_world_tool: np.ndarray, mode: Mode = Mode.TRANSIT, width: float | None = None) -> bool:
        """Whether the gripper (every geometry on the tool's joint: hand, fingers, camera)
        placed at T_world_tool is clear of the static obstacles, without any IK. A cheap
        test that rejects most infeasible grasps before IK is tried. ``width`` (m): with the
        fingers at that opening instead of the model's (the open width)."""
        frame = self.model.frames[self.kin.frame_id(self.kin.robot.tool_frame)]
        T_world_joint = T_world_tool @ np.linalg.inv(frame.placement.homogeneous)
        closing = None if width is None else self._finger_closing()
        req, res = coal.CollisionRequest(), coal.CollisionResult()
        for gi, g in enumerate(self.geom.geometryObjects[:len(self._robot_geoms)]):
            if g.parentJoint != frame.parentJoint:
                continue
            Tg = T_world_joint @ g.placement.homogeneous
            if closing is not None and gi in closing:
                Tg[:3, 3] += T_world_joint[:3, :3] @ closing[gi] * (self.kin.finger_position - width / 2)
            tg = coal.Transform3s(Tg[:3, :3].copy(), Tg[:3, 3].copy())
            for name, oid in self._obstacles.items():
                obst = self.geom.geometryObjects[oid]
                if obst.parentJoint != 0 or (name == _OBJECT and (mode is Mode.CARRY or (
                        mode is Mode.APPROACH and gi in self.finger_geoms))):
                    continue
                To = obst.placement.homogeneous
                req.security_margin = self._margin(gi, oid, mode)
                res.clear()
                if coal.collide(g.geometry, tg, obst.geometry, coal.Transform3s(To[:3, :3].copy(), To[:3, 3].copy()),
                                req, res):
                    return False
        return True

    def is_valid(self, q: np.ndarray, mode: Mode = Mode.TRANSIT) -> bool:
        """True if ``q`` is within joint limits and collision-free for ``mode``."""
        if not self.kin.within_limits(q):
            return False
        data = self._prepare(mode)
        return not pin.computeCollisions(self.model, self.kin.data, self.geom, data, np.asarray(q, float), True)

    def colliding_pairs(self, q: np.ndarray, mode: Mode = Mode.TRANSIT) -> list[tuple[str, str]]:
        """Names of the colliding geometry pairs at ``q`` (for diagnostics)."""
        data = self._prepare(mode)
        pin.computeCollisions(self.model, self.kin.data, self.geom, data, np.asarray(q, float), False)
        out = []
        for k, cp in enumerate(self.geom.collisionPairs):
            if data.activeCollisionPairs[k] and data.collisionResults[k].isCollision():
                out.append((self.geom.geometryObjects[cp.first].name, self.geom.geometryObjects[cp.second].name))
        return out
