"""Controllers (L2, numpy + QP solvers, no torch): the MPC problem definitions, the QP adapter,
LeTac-MPC deployed, model MPC, PD, open loop.
"""
