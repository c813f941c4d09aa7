"""Grasp physics, numpy only (L1): gripper dynamics, object models, gel-object contact, friction, slip, breakage, arm trajectories."""
