"""Long PyBullet suites, run by their own command: python -m pytest sim_tests (see README)."""
