"""The single ``graspapp`` command: one module per verb."""
