"""``graspapp view``: a 3D viewer of trials and grasp outputs in the browser, on viser.

It shows, in the world (robot base) frame: the observed cloud; the ranked grasps as gripper
markers coloured by score (red low, green high), with a top-k slider; the chosen grasp
(blue); the object's true pose in simulation; the workcell; and the robot, animated along
the planned or the executed trajectory. It opens a trial folder (``trials.jsonl`` and each
trial's ``<tag>_scene.npz``), one scene NPZ, or a ``graspapp grasp`` output NPZ; during
``graspapp trial --view`` each finished trial is added as it ends.

Example::

    viewer = Viewer("127.0.0.1", 8080)
    viewer.add(SceneRecord.load("out/trial/cylinder_can_s0_scene.npz"), "cylinder_can_s0")
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np

from graspapp.errors import InputError
from graspapp.geometry.se3 import make_pose, pose_from_pos_quat
from graspapp.robots import GripperSpec, RobotSpec, load_gripper, load_robot, package_share_dir, workcell_boxes
from graspapp.types import GraspSet, SceneRecord

GRASP_MARKER_BAR = 0.004  # m: thickness of the grasp markers' bars
CHOSEN = (40, 90, 255)


def load_scenes(path: Path) -> dict[str, SceneRecord]:
    """A trial folder (every ``*_scene.npz``, in ``trials.jsonl`` order), one scene NPZ, or
    a grasp NPZ from ``graspapp grasp`` -> {name: scene}."""
    path = Path(path)
    if path.is_dir():
        files = {p.name[:-len("_scene.npz")]: p for p in sorted(path.glob("*_scene.npz"))}
        log = path / "trials.jsonl"
        order = []
        if log.exists():
            for line in log.read_text().splitlines():
                try:
                    r = json.loads(line)
                except json.JSONDecodeError:
                    continue
                order.append(f"{r['object']}_s{r['seed']}")
        names = [n for n in order if n in files] + sorted(set(files) - set(order))
        if not names:
            raise InputError(f"'{path}' holds no scene records (*_scene.npz); run graspapp trial --out {path} first")
        return {n: SceneRecord.load(files[n]) for n in names}
    if not path.exists():
        raise InputError(f"'{path}' does not exist; give a trial folder, a *_scene.npz or a graspapp grasp NPZ")
    if path.name.endswith("_scene.npz"):
        return {path.name[:-len("_scene.npz")]: SceneRecord.load(path)}
    return {path.stem: grasp_output_scene(path)}


def grasp_output_scene(path: Path) -> SceneRecord:
    """A ``graspapp grasp`` output (grasps, and the cloud they were made from) as a scene."""
    try:
        d = np.load(path, allow_pickle=False)
        frame, gripper = str(d["frame"]), str(d["gripper"])
        grasps = GraspSet(d["poses"], d["widths"], d["scores"], frame, gripper)
        cloud = d["cloud"]
    except (OSError, KeyError, ValueError) as e:
        raise InputError(f"cannot read grasp NPZ '{path}': {e} (write it with graspapp grasp --out)") from None
    robot = next((n for n in ("fr3", "ur10e") if load_robot(n).gripper.name == gripper), "fr3")
    return SceneRecord(robot, frame, cloud, grasps, chosen=0 if len(grasps) else -1, outcome="grasps only")


def score_colors(scores: np.ndarray) -> np.ndarray:
    """(N, 3) uint8, red (lowest) through yellow to green (highest) within the set."""
    s = np.asarray(scores, float)
    u = (s - s.min()) / (np.ptp(s) or 1.0) if len(s) else s
    r = np.clip(2.0 * (1.0 - u), 0, 1)
    g = np.clip(2.0 * u, 0, 1)
    return (np.stack([r, g, np.zeros_like(u)], 1) * 220).astype(np.uint8)


def grasp_marker(gripper: GripperSpec, bar: float = GRASP_MARKER_BAR):
    """A gripper marker in the grasp frame (stem, bar, two fingers, open): a trimesh."""
    import trimesh

    w, zb, zt = gripper.max_width, gripper.finger_base_z, gripper.finger_tip_z
    parts = [((bar, bar, zb), (0, 0, zb / 2)), ((w + bar, bar, bar), (0, 0, zb)),
             ((bar, bar, zt - zb), (-w / 2, 0, (zb + zt) / 2)), ((bar, bar, zt - zb), (w / 2, 0, (zb + zt) / 2))]
    return trimesh.util.concatenate([trimesh.creation.box(e, make_pose(t=c)) for e, c in parts])


def shape_mesh(kind: int, dims, file: str):
    """A PyBullet visual shape (``sim.objects.visual_shapes``) as a trimesh, or None."""
    import pybullet as pb
    import trimesh

    if kind == pb.GEOM_BOX:
        return trimesh.creation.box(dims)
    if kind == pb.GEOM_SPHERE:
        return trimesh.creation.icosphere(3, dims[0])
    if kind == pb.GEOM_CYLINDER:
        return trimesh.creation.cylinder(dims[1], dims[0], sections=48)
    if kind == pb.GEOM_CAPSULE:
        return trimesh.creation.capsule(dims[0], dims[1])
    if kind == pb.GEOM_MESH and file and Path(file).exists():
        mesh = trimesh.load(file, force="mesh")
        mesh.apply_scale(dims)
        return mesh
    return None


class RobotMeshes:
    """The robot's collision meshes in the viewer, posed by Pinocchio's forward kinematics."""

    def __init__(self, server, robot: RobotSpec, root: str = "/robot"):
        import pinocchio as pin
        import trimesh

        self.pin, self.robot = pin, robot
        self.model, geom = pin.buildModelsFromUrdf(str(robot.urdf_path), package_dirs=[str(package_share_dir())],
                                                   geometry_types=[pin.GeometryType.COLLISION])
        self.geom, self.data, self.gdata = geom, self.model.createData(), pin.GeometryData(geom)
        self.arm_q = [self.model.joints[self.model.getJointId(n)].idx_q for n in robot.arm_joints]
        self.finger_q = [self.model.joints[self.model.getJointId(n)].idx_q for n in robot.finger_joints]
        self.handles = []
        for k, o in enumerate(geom.geometryObjects):
            g = o.geometry
            if hasattr(g, "halfSide"):
                mesh = trimesh.creation.box(2 * np.asarray(g.halfSide))
            elif hasattr(g, "halfLength"):
                mesh = trimesh.creation.cylinder(g.radius, 2 * g.halfLength, sections=32)
            else:
                mesh = trimesh.load(o.meshPath, force="mesh")
                mesh.apply_scale(np.asarray(o.meshScale))
            self.handles.append(server.scene.add_mesh_simple(f"{root}/{k}", mesh.vertices, mesh.faces,
                                                              color=(200, 200, 205)))

    def set(self, q_arm: np.ndarray, width: float) -> None:
        pin = self.pin
        q = pin.neutral(self.model)
        q[self.arm_q] = q_arm
        q[self.finger_q] = width / 2
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata)
        for h, M in zip(self.handles, self.gdata.oMg):
            h.position = M.translation
            h.wxyz = pin.Quaternion(M.rotation).coeffs()[[3, 0, 1, 2]]


class Viewer:
    """A viser server with one scene shown at a time, chosen in the panel."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8080):
        import viser

        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.url = f"http://{host}:{port}"
        self.scenes: dict[str, SceneRecord] = {}
        self.robots: dict[str, RobotMeshes] = {}
        self.lock = threading.Lock()
        self.current: SceneRecord | None = None
        self.nodes: list = []          # the shown scene's nodes (the robot's meshes persist)
        self.object_node = None
        self.grasp_nodes: dict = {}
        gui = self.server.gui
        self.pick = gui.add_dropdown("scene", ("(none)",))
        self.info = gui.add_markdown("")
        self.topk = gui.add_slider("top-k grasps", min=0, max=1, step=1, initial_value=1)
        self.track = gui.add_dropdown("trajectory", ("planned", "executed"))
        self.time = gui.add_slider("time (s)", min=0.0, max=1.0, step=0.02, initial_value=0.0)
        self.play = gui.add_checkbox("play", initial_value=False)
        self.pick.on_update(lambda _: self._select(self.pick.value))
        self.topk.on_update(lambda _: self._draw_grasps())
        self.track.on_update(lambda _: self._set_track())
        self.time.on_update(lambda _: self._pose_at(self.time.value))
        self.server.scene.set_up_direction("+z")
        self._stop = threading.Event()
        threading.Thread(target=self._player, daemon=True).start()

    def add(self, scene: SceneRecord, name: str) -> None:
        """Add a scene (a finished trial) and show it."""
        self.scenes[name] = scene
        self.pick.options = tuple(self.scenes)
        self.pick.value = name
        self._select(name)

    # -- drawing ----------------------------------------------------------------------
    def _select(self, name: str) -> None:
        if name not in self.scenes:
            return
        with self.lock:
            for h in self.nodes:
                h.remove()
            self.nodes = []
            s = self.current = self.scenes[name]
            robot = load_robot(s.robot)
            sc = self.server.scene
            self.nodes.append(sc.add_point_cloud("/cloud", s.cloud, colors=(30, 160, 230), point_size=0.003))
            if s.T_world_cam is not None and s.frame == "world":
                self.nodes.append(sc.add_camera_frustum("/camera", fov=1.0, aspect=4 / 3, scale=0.025,
                                                        color=(120, 120, 120), wxyz=_wxyz(s.T_world_cam),
                                                        position=s.T_world_cam[:3, 3]))
            if s.frame == "world":
                self._draw_cell(robot)
            else:  # a camera-frame grasp output: no robot, no cell
                self._drop_robot()
            self.object_node = self._draw_object(s)
            n = len(s.grasps)
            self.topk.max = max(n, 1)
            self.topk.value = min(n, 20)
            self._draw_grasps()
            self.info.content = (f"**{name}** ({s.robot}): {s.outcome}  \n{n} ranked grasps"
                                 + (f", chosen #{s.chosen}" if s.chosen >= 0 else "")
                                 + ("" if s.frame == "world" else f"  \nframe: {s.frame}"))
        self._set_track()
        if s.frame == "world":
            look = robot.workcell.support_center
            eye = look + np.array([0.45, -0.55, 0.4]) * (1.6 if robot.max_reach > 1 else 1.0)
        else:
            look = s.cloud.mean(0) if len(s.cloud) else np.zeros(3)
            eye = look + np.array([0.0, -0.3, -0.3])
        self.server.initial_camera.look_at, self.server.initial_camera.position = look, eye
        for client in self.server.get_clients().values():
            client.camera.look_at, client.camera.position = look, eye

    def _drop_robot(self) -> None:
        for meshes in self.robots.values():
            for h in meshes.handles:
                h.remove()
        self.robots = {}

    def _draw_cell(self, robot: RobotSpec) -> None:
        sc = self.server.scene
        for b in workcell_boxes(robot.workcell):
            color = {"table": (190, 184, 173), "support": (90, 90, 102)}.get(b.name, (51, 89, 153))
            self.nodes.append(sc.add_box(f"/cell/{b.name}", dimensions=b.size, color=color,
                                         position=b.T_world_box[:3, 3], wxyz=_wxyz(b.T_world_box),
                                         opacity=0.6 if b.name == "table" else 1.0))
        if robot.name not in self.robots:
            self._drop_robot()
            self.robots = {robot.name: RobotMeshes(self.server, robot)}

    def _draw_object(self, s: SceneRecord):
        """The object's visual shapes at its true pose (centre-of-mass frame), or None."""
        import trimesh

        meshes = [m.apply_transform(T) for kind, dims, file, T in s.object_shapes
                  if (m := shape_mesh(kind, dims, file)) is not None]
        if not meshes or s.T_world_object is None:
            return None
        mesh = trimesh.util.concatenate(meshes)
        T = s.T_world_object
        node = self.server.scene.add_frame("/object", axes_length=0.05, axes_radius=0.002, wxyz=_wxyz(T),
                                           position=T[:3, 3])
        self.server.scene.add_mesh_simple("/object/mesh", mesh.vertices, mesh.faces, color=(230, 140, 60),
                                          opacity=0.55)  # removed with its parent
        self.nodes.append(node)
        return node

    def _draw_grasps(self) -> None:
        s = self.current
        if s is None:
            return
        for name in ("/grasps", "/chosen"):
            h = self.grasp_nodes.pop(name, None)
            if h is not None:
                h.remove()
        gripper = load_gripper(s.grasps.gripper)
        marker = grasp_marker(gripper)
        k = int(self.topk.value)
        g = s.grasps.select(np.arange(min(k, len(s.grasps))))
        sc = self.server.scene
        if len(g):
            self.grasp_nodes["/grasps"] = sc.add_batched_meshes_simple(
                "/grasps", marker.vertices, marker.faces, batched_wxyzs=np.array([_wxyz(T) for T in g.poses]),
                batched_positions=g.poses[:, :3, 3], batched_colors=score_colors(s.grasps.scores)[:len(g)])
        if s.chosen >= 0:
            T = s.grasps.poses[s.chosen]
            thick = grasp_marker(gripper, 2.5 * GRASP_MARKER_BAR)
            self.grasp_nodes["/chosen"] = sc.add_mesh_simple("/chosen", thick.vertices, thick.faces, color=CHOSEN,
                                                             wxyz=_wxyz(T), position=T[:3, 3])

    # -- animation --------------------------------------------------------------------
    def _samples(self):
        s = self.current
        if s is None:
            return None, 0.0
        if self.track.value == "executed" and s.executed is not None:
            return s.executed, s.executed_dt
        if s.planned is not None:
            return s.planned, s.planned_dt
        return None, 0.0

    def _set_track(self) -> None:
        rows, dt = self._samples()
        self.time.max = max((len(rows) - 1) * dt, 0.02) if rows is not None else 0.02
        self.time.value = 0.0
        self._pose_at(0.0)

    def _pose_at(self, t: float) -> None:
        s = self.current
        if s is None or s.frame != "world":
            return
        rows, dt = self._samples()
        robot = load_robot(s.robot)
        with self.lock:
            meshes = self.robots.get(s.robot)
            if meshes is None:
                return
            if rows is None:  # nothing planned: the robot at home, the object where it rests
                meshes.set(robot.home, robot.gripper.max_width)
                return
            k = min(int(round(t / dt)), len(rows) - 1)
            meshes.set(rows[k, :-1], rows[k, -1])
            if self.object_node is not None:  # the object moves with the executed trace only
                T = (pose_from_pos_quat(s.object_track[k, :3], s.object_track[k, 3:])
                     if rows is s.executed and s.object_track is not None else s.T_world_object)
                self.object_node.position, self.object_node.wxyz = T[:3, 3], _wxyz(T)

    def _player(self) -> None:
        while not self._stop.is_set():
            time.sleep(0.05)
            if self.play.value and self.current is not None:
                t = self.time.value + 0.05
                self.time.value = 0.0 if t > self.time.max else t

    def close(self) -> None:
        self._stop.set()
        self.server.stop()


def _wxyz(T: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(T)[:3, :3]).as_quat()
    return np.array([w, x, y, z])
