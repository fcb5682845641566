"""Grasps from elsewhere: a file (``file``) or another program (``external``).

Grasp NPZ format (read by both, written by ``graspapp grasp``):
  poses (N, 4, 4) float, T_frame_grasp; widths (N,) metres; optional scores (N,);
  frame: "camera" or "world" (or the input cloud's frame); optional convention:
  one of ``graspapp.geometry.gripper.CONVENTIONS`` (default "acronym").

``external`` runs a command template with ``{input}``, ``{output}``, ``{num_grasps}`` and
``{seed}`` filled in. The input NPZ holds ``points``, ``normals`` (camera frame),
``T_world_cam`` and, when available, ``depth``, ``mask``, ``rgb`` and ``K``; the command must
write the grasp NPZ to ``{output}``. A model living in its own environment is one flag away::

    graspapp trial --generator external \\
        --set 'generator.options.external.command=conda run -n cgn python infer.py {input} {output}'
"""

from __future__ import annotations

import shlex
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from graspapp.errors import GraspAppError, InputError
from graspapp.generators.base import GraspGenerator, register_generator
from graspapp.geometry.gripper import CONVENTIONS, from_convention
from graspapp.robots import GripperSpec, load_gripper
from graspapp.types import GraspSet, Observation, PointCloud


def read_grasp_npz(path: str | Path, gripper: GripperSpec) -> GraspSet:
    """Read and validate a grasp NPZ (see the module docstring) into graspapp's convention."""
    try:
        d = np.load(path, allow_pickle=False)
        poses = np.asarray(d["poses"], dtype=float)
        widths = np.asarray(d["widths"], dtype=float) if "widths" in d else None
        frame = str(d["frame"]) if "frame" in d else None
        convention = str(d["convention"]) if "convention" in d else "acronym"
        scores = np.asarray(d["scores"], dtype=float) if "scores" in d else None
        for_gripper = load_gripper(str(d["gripper"])) if "gripper" in d else gripper
    except (OSError, ValueError, KeyError) as e:
        raise InputError(f"cannot read grasp NPZ '{path}': {e} (need poses (N,4,4), widths (N,), frame)") from None
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise InputError(f"'{path}': poses must have shape (N, 4, 4), got {poses.shape}")
    if widths is None or frame is None:
        raise InputError(f"'{path}' needs 'widths' (N,) in metres and 'frame' ('camera' or 'world')")
    if convention not in CONVENTIONS:
        raise InputError(f"'{path}': unknown convention '{convention}'; valid: {', '.join(CONVENTIONS)}")
    if widths.size and widths.max() > 1.0:
        raise InputError(f"'{path}': widths up to {widths.max():.1f} look like millimetres; use metres")
    if scores is None:
        scores = np.zeros(len(poses))
    poses = from_convention(poses, convention, "acronym", for_gripper)
    return GraspSet(poses, widths, scores, frame, for_gripper.name)


@register_generator("file")
class FileGenerator(GraspGenerator):
    name = "file"
    seeded = False  # the same grasps for every seed

    def __init__(self, gripper: GripperSpec, path: str | None = None):
        if not path:
            raise InputError("the file generator needs a path: --set generator.options.file.path=grasps.npz")
        self.gripper, self.path = gripper, Path(path)
        if not self.path.exists():
            raise InputError(f"grasp file '{self.path}' does not exist")

    def generate(self, cloud: PointCloud, num_grasps: int, *, seed: int,
                 observation: Observation | None = None) -> GraspSet:
        grasps = read_grasp_npz(self.path, self.gripper)
        return grasps.select(np.arange(min(num_grasps, len(grasps))))


@register_generator("external")
class ExternalGenerator(GraspGenerator):
    name = "external"
    deterministic = False  # whatever the program does
    seeded = False  # asked once per pick: many models ignore the seed, and each call may take seconds

    def __init__(self, gripper: GripperSpec, command: str | None = None, timeout: float = 120.0):
        if not command or "{input}" not in command or "{output}" not in command:
            raise InputError("the external generator needs a command with {input} and {output}: "
                             "--set 'generator.options.external.command=python my_model.py {input} {output}'")
        self.gripper, self.command, self.timeout = gripper, command, timeout

    def generate(self, cloud: PointCloud, num_grasps: int, *, seed: int,
                 observation: Observation | None = None) -> GraspSet:
        with tempfile.TemporaryDirectory(prefix="graspapp-ext-") as tmp:
            inp, out = Path(tmp) / "observation.npz", Path(tmp) / "grasps.npz"
            arrays = dict(points=cloud.points, frame=np.array(cloud.frame), num_grasps=num_grasps, seed=seed)
            if cloud.normals is not None:
                arrays["normals"] = cloud.normals
            if observation is not None:
                arrays.update(depth=observation.depth, mask=observation.mask, K=observation.intrinsics.K,
                              T_world_cam=observation.T_world_cam)
                if observation.rgb is not None:
                    arrays["rgb"] = observation.rgb
            np.savez(inp, **arrays)
            cmd = self.command.format(input=shlex.quote(str(inp)), output=shlex.quote(str(out)),
                                      num_grasps=num_grasps, seed=seed)
            try:
                r = subprocess.run(cmd, shell=True, capture_output=True, text=True, timeout=self.timeout)
            except subprocess.TimeoutExpired:
                raise GraspAppError(f"external generator timed out after {self.timeout:.0f} s: {cmd}") from None
            if r.returncode != 0:
                last = (r.stderr.strip().splitlines() or ["(no stderr)"])[-1]
                raise GraspAppError(f"external generator exited {r.returncode}: {last}")
            if not out.exists():
                raise GraspAppError(f"external generator wrote no grasps to {{output}}: {cmd}")
            grasps = read_grasp_npz(out, self.gripper)
        return grasps.select(np.arange(min(num_grasps, len(grasps))))
