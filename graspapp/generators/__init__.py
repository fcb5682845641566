"""Grasp generators: one contract, chosen by name from a registry.

Importing this package registers the built-in backends (antipodal, file, external,
graspldm, graspvae) and the learned `classifier` ranker.
"""

from graspapp.generators.base import GraspGenerator, list_generators, make_generator, register_generator
from graspapp.generators import antipodal, external, learned  # noqa: F401  (registration)

__all__ = ["GraspGenerator", "list_generators", "make_generator", "register_generator"]
