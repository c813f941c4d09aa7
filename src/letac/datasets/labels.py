"""Labelling rules of the paper (Sec. III-D) shared by every reader and by the collector.

* Trials without slip get a pseudo-label from a straight line fitted, per material, to the
  measured p_slip of the other trials against their load (Coulomb: more load, tighter slip width).
* Frames without contact get p = 30 mm, p_slip = 28.5 mm + U(-0.5, 0.5) mm and
  v = (p_slip - p) / 3 s, so a model learns to keep closing when it feels nothing.
* Frames with contact get a training velocity v ~ U(-1, 1) mm/s.

Symbols (paper -> code -> unit):
    p_slip                 -> p_slip_mm / label_mm        -> mm
    r or F_ext (the load)  -> load                        -> mm (authors' r) or N
    RAND(-0.5, 0.5)        -> jitter_mm                   -> mm
    3 (seconds)            -> horizon_s                   -> s
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.errors import DataError

__all__ = ["EmptyFrameRule", "LoadLine", "contact_velocities_mm_s", "empty_frame_labels", "fit_load_line"]


@dataclass(frozen=True, slots=True)
class LoadLine:
    """p_slip = intercept_mm + slope_mm_per_unit * load, fitted on one material's measured trials."""

    slope_mm_per_unit: float
    intercept_mm: float
    n_points: int

    def predict_mm(self, load: float) -> float:
        """Pseudo-label (mm) at ``load`` (same unit as the fit: mm of r, or N)."""
        return float(self.intercept_mm + self.slope_mm_per_unit * load)


def fit_load_line(
    load: NDArray[np.float64],
    p_slip_mm: NDArray[np.float64],
    weights: NDArray[np.float64] | None = None,
    *,
    what: str = "material",
) -> LoadLine:
    """Weighted least-squares line of ``p_slip_mm`` on ``load``.

    With a single distinct load (or one point) the slope is 0 and the line is the weighted mean;
    with no points at all there is nothing to fit and a :class:`DataError` names ``what``.
    """
    x = np.asarray(load, dtype=np.float64)
    y = np.asarray(p_slip_mm, dtype=np.float64)
    w = np.ones_like(x) if weights is None else np.asarray(weights, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y) & (w > 0)
    x, y, w = x[ok], y[ok], w[ok]
    if x.size == 0:
        raise DataError(
            f"{what}: no trial with a measured slip to fit pseudo-labels on; "
            "collect more trials or larger loads"
        )
    sw = float(w.sum())
    mx = float((w * x).sum() / sw)
    my = float((w * y).sum() / sw)
    sxx = float((w * (x - mx) ** 2).sum())
    if sxx <= 1e-12 * max(1.0, mx * mx) * sw:
        return LoadLine(0.0, my, int(x.size))
    slope = float((w * (x - mx) * (y - my)).sum() / sxx)
    return LoadLine(slope, my - slope * mx, int(x.size))


@dataclass(frozen=True, slots=True)
class EmptyFrameRule:
    """The paper's rule for frames without contact (defaults are the paper's numbers)."""

    width_mm: float = 30.0
    label_mm: float = 28.5
    jitter_mm: float = 0.5
    horizon_s: float = 3.0

    def __post_init__(self) -> None:
        require(self.jitter_mm >= 0.0, "empty-frame jitter_mm must be >= 0")
        require(self.horizon_s > 0.0, "empty-frame horizon_s must be > 0")


def empty_frame_labels(
    n_frames: int, rule: EmptyFrameRule, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(labels_mm, velocities_mm_s) of ``n_frames`` no-contact frames, drawn per frame from ``rng``."""
    labels = rule.label_mm + rng.uniform(-rule.jitter_mm, rule.jitter_mm, size=n_frames)
    velocities = (labels - rule.width_mm) / rule.horizon_s
    return labels, velocities


def contact_velocities_mm_s(
    n_frames: int, max_abs_mm_s: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Training velocities of contact frames, U(-max, max) mm/s per frame (the paper: max = 1)."""
    return rng.uniform(-max_abs_mm_s, max_abs_mm_s, size=n_frames)
