"""The grasp data engine: object sets (procedural, pybullet_data, user meshes), grasp
candidates, physics labels (``graspapp.labeller``), ACRONYM-format I/O, partial-view
rendering, validation against ACRONYM's FleX labels."""
