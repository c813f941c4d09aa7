"""Grasp data sets on disk (L1.5, numpy + zarr + OpenCV, no torch): our zarr format, the authors' released format, trial-level splits."""
