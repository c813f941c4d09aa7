"""Shared fixtures for controller tests: a factory for every registered controller (letac with the
stand-in model, no checkpoint) and seeded random observation streams."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from letac.control.registry import make_controller
from letac.control.standin import standin_model
from letac.interfaces import Controller
from letac.types import GripperState, Observation, TactileFeatures, TactileFrame

FRAME_HW = (48, 64)


def reference_image() -> np.ndarray:
    """A fixed no-contact frame (smooth gradient), small to keep tests fast."""
    h, w = FRAME_HW
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([90 + 40 * x / w, 100 + 30 * y / h, 120 + 0 * x], axis=-1)
    return img.astype(np.uint8)


def build(name: str) -> Controller:
    """A fresh controller by registry name (letac: stand-in model)."""
    if name == "letac":
        return make_controller("letac", model=standin_model(reference_image()))
    return make_controller(name)


@pytest.fixture
def controller_factory() -> Callable[[str], Controller]:
    """``factory(name)`` builds a fresh controller."""
    return build


def random_observations(seed: int, n: int, *, adversarial: bool = True) -> Iterator[Observation]:
    """A seeded stream of plausible and (if ``adversarial``) hostile observations."""
    rng = np.random.default_rng(seed)
    ref = reference_image()
    width = 40.0
    t = 0.0
    for k in range(n):
        t += 1.0 / 60.0
        width = float(np.clip(width + rng.normal(0.0, 0.3), 0.0, 110.0))
        force = float(abs(rng.normal(5.0, 5.0)))
        c = float(abs(rng.normal(900.0, 600.0)))
        d = float(abs(rng.normal(20.0, 30.0)))
        valid = bool(rng.random() > 0.1)
        image = np.clip(ref.astype(np.int16) + rng.integers(-30, 30, size=ref.shape), 0, 255).astype(np.uint8)
        frame: TactileFrame | None = TactileFrame(image=image, time_s=t, seq=k)
        features: TactileFeatures | None = TactileFeatures(c, d, valid=valid)
        time_s = t
        if adversarial:
            r = rng.random()
            if r < 0.05:
                width = math.nan if rng.random() < 0.5 else math.inf
            elif r < 0.10:
                force = math.nan if rng.random() < 0.5 else -math.inf
            elif r < 0.15:
                features = TactileFeatures(math.nan, math.inf, valid=True)
            elif r < 0.20:
                features = None
            elif r < 0.25:
                frame = None
            elif r < 0.30:
                frame = TactileFrame(image=np.zeros_like(ref), time_s=t, seq=k)
            elif r < 0.33:
                time_s = math.nan
            elif r < 0.36:
                features = TactileFeatures(1e12, 1e12, valid=True)
            elif r < 0.39:
                features = TactileFeatures(-5.0, -1.0, valid=True)
        state = GripperState(time_s=time_s, width_mm=width, speed_mm_s=float(rng.normal(0, 2)), force_n=force)
        yield Observation(time_s=time_s, gripper=state, frame=frame, features=features)
        if not math.isfinite(width):
            width = 40.0
