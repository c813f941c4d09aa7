"""Tactile optics and perception (L1, numpy + OpenCV): GelSight-type rendering, marker tracking,
depth reconstruction, contact area, streaming features.
"""
