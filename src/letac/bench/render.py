"""Speed of the simulated GelSight: a deterministic mix of contact patches and the renderer's
frames per second over them (``letac bench sim``, ``letac bench tactile``)."""

from __future__ import annotations

import statistics
import time

import numpy as np

from letac.tactile.render import GelSightRenderer, RenderConfig
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec

__all__ = ["benchmark_patches", "benchmark_render_fps"]


def benchmark_patches(n: int = 24, seed: int = 0) -> list[ContactPatch]:
    """A deterministic mix of realistic contacts (spheres, cylinders, boxes, soft and textured
    objects, shear and partial slip) of the sizes the grasp simulator produces; for benchmarks."""
    rng = np.random.default_rng(seed)
    patches: list[ContactPatch] = []
    kinds = (
        SurfaceKind.SPHERE,
        SurfaceKind.CYLINDER,
        SurfaceKind.BOX,
        SurfaceKind.ELLIPSOID,
        SurfaceKind.FLAT,
    )
    for i in range(n):
        kind = kinds[i % len(kinds)]
        conformity = float(rng.choice([0.0, 0.3, 0.7, 0.9]))
        gel_depth = float(rng.uniform(0.15, 0.9)) * (1.0 - 0.7 * conformity)
        squeeze = gel_depth / max(1.0 - conformity, 0.1)
        spec = SurfaceSpec(
            kind=kind,
            radius_mm=float(rng.uniform(4.0, 25.0)),
            radius2_mm=float(rng.uniform(6.0, 30.0)),
            size_mm=(float(rng.uniform(6.0, 30.0)), float(rng.uniform(6.0, 30.0))),
            fillet_mm=float(rng.uniform(0.5, 3.0)),
            axis_deg=float(rng.uniform(-90.0, 90.0)),
            texture_amplitude_mm=float(rng.choice([0.0, 0.0, 0.02])),
            texture_wavelength_mm=float(rng.uniform(0.5, 2.0)),
            texture_seed=i,
        )
        shear = rng.normal(0.0, 0.25, size=2)
        patches.append(
            ContactPatch(
                surface=spec,
                gel_depth_mm=gel_depth,
                squeeze_mm=squeeze,
                conformity=conformity,
                center_mm=(float(rng.uniform(-3.0, 3.0)), float(rng.uniform(-2.0, 2.0))),
                shear_mm=(float(shear[0]), float(shear[1])),
                stick_ratio=float(rng.uniform(0.3, 1.0)),
                slip_mm=(0.0, 0.0),
                normal_force_n=float(rng.uniform(2.0, 20.0)),
                shear_force_n=(float(rng.normal(0.0, 2.0)), float(rng.normal(0.0, 2.0))),
            )
        )
    return patches


def benchmark_render_fps(n_frames: int = 300, repeats: int = 5, *, with_truth: bool = True) -> float:
    """Median frames per second of :class:`GelSightRenderer` at 240 x 320 over realistic patches.

    Each repeat renders ``n_frames`` frames cycling through :func:`benchmark_patches` (one frame
    in eight without contact, as between grasps), with ground truth unless ``with_truth`` is
    False. Runs in the calling thread; pin the process to one core for a one-core figure.
    """
    renderer = GelSightRenderer(RenderConfig())
    patches: list[ContactPatch | None] = list(benchmark_patches())
    patches = [None if i % 8 == 7 else p for i, p in enumerate(patches)]
    renderer.render(patches[0], seq=0, with_truth=with_truth)  # warm caches (texture tiles)
    for p in patches:
        renderer.render(p, seq=1, with_truth=with_truth)
    rates: list[float] = []
    for _ in range(max(repeats, 1)):
        start = time.perf_counter()
        for i in range(n_frames):
            renderer.render(patches[i % len(patches)], seq=i, time_s=i / 25.0, with_truth=with_truth)
        elapsed = time.perf_counter() - start
        rates.append(n_frames / max(elapsed, 1e-12))
    return float(statistics.median(rates))
