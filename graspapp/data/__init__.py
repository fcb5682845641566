"""Grasp data: ACRONYM-format I/O (and later the physics-labelled data engine)."""
