"""Motion: kinematics (Pinocchio), collision (coal), planning (OMPL), timing (Ruckig)."""
