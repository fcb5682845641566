"""The generator contract and registry.

A generator maps an object point cloud to grasps in the *same frame* as the cloud, in the
graspapp gripper convention (see ``graspapp.geometry.gripper``)::

    generate(cloud, num_grasps, *, seed, observation=None) -> GraspSet

``observation`` (the masked RGB-D capture the cloud came from) is there for backends that
want the image; most ignore it. It may return fewer than ``num_grasps`` (an analytic method can run out of candidates) but
never more. Backends register a class or factory ``factory(gripper: GripperSpec, *, option=default, ...)``:
its keyword parameters are the backend's options (``graspapp list generators`` shows them).

Example::

    gen = make_generator("antipodal", gripper=load_gripper("franka_hand"))
    grasps = gen.generate(cloud, 100, seed=0)
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from graspapp.registry import Registry
from graspapp.robots import GripperSpec
from graspapp.types import GraspSet, Observation, PointCloud

REGISTRY: Registry["GraspGenerator"] = Registry("generator", builtins=("graspapp.generators",))


class GraspGenerator(ABC):
    name: str = "?"
    deterministic: bool = True  # same cloud + seed -> same grasps
    seeded: bool = True  # another seed draws other grasps (a pick may ask again: generator.batches)
    slow_first_call: bool = False  # the first call loads or compiles something (Pipeline.warm_up runs it)

    @abstractmethod
    def generate(self, cloud: PointCloud, num_grasps: int, *, seed: int,
                 observation: Observation | None = None) -> GraspSet: ...


register_generator = REGISTRY.register
list_generators = REGISTRY.names


def make_generator(name: str, gripper: GripperSpec, **options) -> GraspGenerator:
    return REGISTRY.make(name, gripper=gripper, **options)
