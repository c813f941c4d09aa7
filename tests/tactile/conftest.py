"""Fixtures for the perception tests: the simulated sensor and contact patches with known truth."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from letac.tactile.depth import CALIBRATION_BALL_MM, CALIBRATION_PRESSES, simulated_calibration
from letac.tactile.depth import ball_press_patch as ball_patch
from letac.tactile.render import GelSightRenderer
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec

MM_PER_PX = 0.063


@pytest.fixture(scope="module")
def renderer() -> Any:
    """The default simulated GelSight (240 x 320)."""
    return GelSightRenderer()


def rigid_patches(n: int, seed: int, shear_std_mm: float = 0.2) -> list[ContactPatch]:
    """Rigid spheres, cylinders and small boxes whose contact lies inside the view, with shear."""
    rng = np.random.default_rng(seed)
    kinds = (SurfaceKind.SPHERE, SurfaceKind.CYLINDER, SurfaceKind.BOX)
    out = []
    for i in range(n):
        spec = SurfaceSpec(
            kind=kinds[i % 3],
            radius_mm=float(rng.uniform(3.0, 12.0)),
            size_mm=(float(rng.uniform(5.0, 9.0)), float(rng.uniform(4.0, 7.0))),
            fillet_mm=1.0,
            axis_deg=float(rng.uniform(-90.0, 90.0)),
        )
        depth = float(rng.uniform(0.2, 0.6))
        shear = rng.normal(0.0, shear_std_mm, 2)
        out.append(
            ContactPatch(
                surface=spec,
                gel_depth_mm=depth,
                squeeze_mm=depth,
                conformity=0.0,
                center_mm=(float(rng.uniform(-2.0, 2.0)), float(rng.uniform(-1.5, 1.5))),
                shear_mm=(float(shear[0]), float(shear[1])),
            )
        )
    return out


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks."""
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else 1.0


class SimHelpers:
    """The helpers above, handed to tests as a fixture (conftest modules are not importable)."""

    mm_per_px = MM_PER_PX
    calibration_presses = CALIBRATION_PRESSES
    calibration_ball_mm = CALIBRATION_BALL_MM
    ball_patch = staticmethod(ball_patch)
    rigid_patches = staticmethod(rigid_patches)
    iou = staticmethod(iou)


@pytest.fixture(scope="session")
def sim() -> SimHelpers:
    """Patch builders and metrics for tests against simulator ground truth."""
    return SimHelpers()


@pytest.fixture(scope="module")
def calibration(renderer: Any) -> Any:
    """A depth calibration from simulated 4 mm ball presses, contact circles located in the images."""
    return simulated_calibration(renderer)
