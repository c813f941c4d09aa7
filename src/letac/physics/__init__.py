"""Grasp physics, numpy only (L1).

Gripper dynamics (:mod:`.gripper`), object models and the catalogue loader (:mod:`.objects`),
gel-object contact and friction (:mod:`.contact`), and the paper's arm trajectories
(:mod:`.trajectories`). :mod:`letac.sim.world` steps them together.
"""
