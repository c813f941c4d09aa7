"""Marker detection and frame-to-frame tracking on GelSight-type images.

A GelSight gel carries a grid of small dark dots. We find them in a reference frame, then follow
each one from frame to frame with a small search window around its last position, so the cost per
frame grows with the number of markers, not with the image size.

Darkness map. A morphological closing (max then min filter) with a kernel larger than a marker
removes the dark dots and keeps the smooth shading of the gel, so ``closed - gray`` is the
darkness of each pixel relative to its local background. It is insensitive to slow lighting
change and to the colour shading of a contact, which is why markers inside a contact stay
trackable. The same closed image serves the difference-image contact area (``contact.py``).

Symbols (paper Sec. IV -> code -> unit):
    marker displacement u_k      -> ``displacement_px[k]``         px (x right, y down)
    d = |sum_k u_k|              -> ``marker_signal_px``            px
    marker position              -> ``positions_px[k]``             px
    grid spacing                 -> ``MarkerGrid.spacing_px``       px (along x, along y)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.errors import InputError, TrackingLostError

__all__ = [
    "MarkerConfig",
    "MarkerGrid",
    "MarkerTracker",
    "MarkerTracking",
    "as_u8",
    "check_image",
    "darkness_map",
    "detect_markers",
    "fit_grid",
    "image_content_problem",
    "marker_signal_px",
    "structuring_square",
]


@dataclass(frozen=True)
class MarkerConfig:
    """Settings of marker detection and tracking (pixels unless named otherwise).

    ``closing_kernel_px`` must exceed a marker's diameter (odd). Detection keeps darkness maxima
    above ``detect_threshold_frac`` of the frame's strongest marker contrast and at least
    ``min_contrast`` grey levels dark. ``search_radius_frac`` is the coarse search radius around
    a marker's last position as a fraction of the smaller grid spacing (so a marker cannot jump
    onto its neighbour); ``refine_radius_px`` the half-size of the sub-pixel centroid window;
    ``refine_iterations`` mean-shift steps; the centroid weighs only darkness above
    ``core_frac`` of the marker's peak (and above ``weight_floor_frac`` of the frame's strongest
    marker contrast). A tracked marker is valid when its dark mass is at least
    ``min_mass_ratio`` of its reference mass, its window lies inside the image (centre at least
    ``edge_margin_px`` from the border), and its displacement differs from the median of its
    grid neighbours' by less than ``outlier_frac`` of the spacing. A frame whose valid fraction
    falls below ``min_valid_fraction`` has lost tracking.
    """

    closing_kernel_px: int = 9
    detect_threshold_frac: float = 0.35
    min_contrast: float = 12.0
    search_radius_frac: float = 0.42
    refine_radius_px: int = 5
    refine_iterations: int = 2
    weight_floor_frac: float = 0.2
    core_frac: float = 0.0
    min_mass_ratio: float = 0.3
    outlier_frac: float = 0.3
    min_valid_fraction: float = 0.5
    edge_margin_px: float = 1.0

    def __post_init__(self) -> None:
        require(
            self.closing_kernel_px >= 3 and self.closing_kernel_px % 2 == 1,
            "closing_kernel_px must be an odd integer >= 3",
        )
        require(0.0 < self.detect_threshold_frac < 1.0, "detect_threshold_frac must be in (0, 1)")
        require(self.min_contrast > 0.0, "min_contrast must be > 0")
        require(0.05 <= self.search_radius_frac <= 0.5, "search_radius_frac must be in [0.05, 0.5]")
        require(1 <= self.refine_radius_px <= 12, "refine_radius_px must be in [1, 12]")
        require(1 <= self.refine_iterations <= 10, "refine_iterations must be in [1, 10]")
        require(0.0 <= self.weight_floor_frac < 1.0, "weight_floor_frac must be in [0, 1)")
        require(0.0 <= self.core_frac < 1.0, "core_frac must be in [0, 1)")
        require(0.0 < self.min_mass_ratio < 1.0, "min_mass_ratio must be in (0, 1)")
        require(0.0 < self.outlier_frac <= 1.0, "outlier_frac must be in (0, 1]")
        require(0.0 < self.min_valid_fraction <= 1.0, "min_valid_fraction must be in (0, 1]")
        require(self.edge_margin_px >= 0.0, "edge_margin_px must be >= 0")


def check_image(
    image: object, shape: tuple[int, int] | None = None, what: str = "image"
) -> NDArray[np.uint8]:
    """Return ``image`` as a contiguous (H, W, 3) uint8 RGB array or raise InputError.

    Floating-point images (including ones holding NaN) are refused rather than converted, because
    their scale (0-1 or 0-255) is ambiguous; ``shape`` (H, W) pins the expected size.
    """
    if not isinstance(image, np.ndarray):
        raise InputError(f"{what} must be a numpy array (H, W, 3) uint8 RGB, got {type(image).__name__}")
    if image.dtype != np.uint8:
        nan_note = ""
        if np.issubdtype(image.dtype, np.floating) and bool(np.isnan(image).any()):
            nan_note = " (it holds NaN)"
        raise InputError(
            f"{what} must be uint8 RGB, got dtype {image.dtype}{nan_note}; convert with "
            "np.clip(x, 0, 255).astype(np.uint8)"
        )
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"{what} must have shape (H, W, 3), got {image.shape}")
    if shape is not None and image.shape[:2] != tuple(shape):
        raise InputError(
            f"{what} is {image.shape[0]}x{image.shape[1]} but the reference is {shape[0]}x{shape[1]}; "
            "reset() with a reference frame from this sensor"
        )
    if image.shape[0] < 32 or image.shape[1] < 32:
        raise InputError(f"{what} is too small ({image.shape[0]}x{image.shape[1]}); need at least 32x32")
    return np.ascontiguousarray(image)


def as_u8(array: object) -> NDArray[np.uint8]:
    """``array`` (an OpenCV result) typed as a uint8 array; no copy when it already is one."""
    return np.asarray(array, dtype=np.uint8)


def structuring_square(size_px: int) -> NDArray[np.uint8]:
    """A ``size_px`` x ``size_px`` rectangular structuring element."""
    return as_u8(cv2.getStructuringElement(cv2.MORPH_RECT, (size_px, size_px)))


def image_content_problem(gray: NDArray[np.uint8]) -> str:
    """Why a grey frame cannot be used ('' when it can): all black, saturated or flat.

    Judged on every 4th pixel in each direction (cheap, and enough for these global checks).
    """
    sub = gray[::4, ::4]
    mean, std = cv2.meanStdDev(sub)
    if float(mean[0, 0]) < 8.0:
        return "frame is (nearly) all black; check the camera and its LEDs"
    if float(np.count_nonzero(sub >= 250)) > 0.5 * sub.size:
        return "frame is saturated (over half the pixels at 250+); lower the camera exposure"
    if float(std[0, 0]) < 1.0:
        return "frame is flat (no markers or shading visible); check the camera"
    return ""


def darkness_map(
    image: NDArray[np.uint8], kernel: NDArray[np.uint8]
) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]]:
    """(darkness, closed colour image, grey image) of an RGB frame.

    ``closed`` is the frame with dark features smaller than ``kernel`` removed (per channel);
    ``darkness = gray(closed) - gray(frame)`` (uint8, saturating), large on markers.
    """
    closed = as_u8(cv2.morphologyEx(image, cv2.MORPH_CLOSE, kernel))
    gray = as_u8(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY))
    gray_closed = cv2.cvtColor(closed, cv2.COLOR_RGB2GRAY)
    dark = as_u8(cv2.subtract(gray_closed, gray))
    return dark, closed, gray


_OFFSETS: dict[int, tuple[NDArray[np.intp], NDArray[np.intp]]] = {}


def _window_offsets(radius: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Flattened (dx, dy) offsets of a square window of half-size ``radius`` (cached, read-only)."""
    cached = _OFFSETS.get(radius)
    if cached is None:
        r = np.arange(-radius, radius + 1)
        dy, dx = np.meshgrid(r, r, indexing="ij")
        cached = (dx.ravel().astype(np.intp), dy.ravel().astype(np.intp))
        for a in cached:
            a.setflags(write=False)
        _OFFSETS[radius] = cached
    return cached


_RINGS: dict[int, tuple[NDArray[np.intp], NDArray[np.float32], NDArray[np.float32]]] = {}


def _ring_plane(radius: int) -> tuple[NDArray[np.intp], NDArray[np.float32], NDArray[np.float32]]:
    """(border-ring indices, pseudo-inverse of the plane design on the ring, plane design on the
    whole window) of a square window; cached."""
    cached = _RINGS.get(radius)
    if cached is None:
        dx, dy = _window_offsets(radius)
        ring = np.flatnonzero((np.abs(dx) == radius) | (np.abs(dy) == radius)).astype(np.intp)
        design = np.column_stack([np.ones(len(dx)), dx, dy]).astype(np.float64)
        pinv = np.linalg.pinv(design[ring])
        cached = (ring, pinv.astype(np.float32), design.astype(np.float32))
        _RINGS[radius] = cached
    return cached


class _PaddedMap:
    """A 2-D map padded with zeros by ``pad`` px, flattened, for fast window gathers."""

    def __init__(self, values: NDArray[np.uint8], pad: int) -> None:
        self.h, self.w = values.shape
        self.pad = pad
        padded = cv2.copyMakeBorder(values, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
        self.wp = self.w + 2 * pad
        self.flat = as_u8(padded).ravel()

    def gather(
        self,
        cx: NDArray[np.intp],
        cy: NDArray[np.intp],
        dx: NDArray[np.intp],
        dy: NDArray[np.intp],
        radius: int,
    ) -> tuple[NDArray[np.uint8], NDArray[np.intp], NDArray[np.intp]]:
        """Window values (K, n) around integer centres, which are first clamped so that windows of
        ``radius`` stay inside the padded map; returns (values, clamped cx, clamped cy)."""
        lo = radius - self.pad
        cx = np.clip(cx, lo, self.w - 1 - lo)
        cy = np.clip(cy, lo, self.h - 1 - lo)
        base = (cy + self.pad) * self.wp + (cx + self.pad)
        return self.flat[base[:, None] + (dy * self.wp + dx)[None, :]], cx, cy


def _refine_centroids(
    dark: _PaddedMap,
    start_px: NDArray[np.float64],
    radius: int,
    iterations: int,
    floor: float,
    peak_frac: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Mean-shift darkness-weighted centroids around ``start_px`` (K, 2).

    Each window's weights are its darkness minus max(``floor``, ``peak_frac`` x the window's
    peak), clipped at 0: only the marker's dark core counts, not a fainter shading band (a
    contact's edge) that runs past it. Returns (positions, mass, peak, inside): ``mass`` is the
    sum of darkness above ``floor`` in the final window, ``peak`` its largest darkness,
    ``inside`` whether the window lay fully in the image.
    """
    dx, dy = _window_offsets(radius)
    dxf = dx.astype(np.float32)
    dyf = dy.astype(np.float32)
    ring, ring_pinv, _ = _ring_plane(radius)
    pos = start_px.astype(np.float64).copy()
    mass = np.zeros(len(pos))
    peak = np.zeros(len(pos))
    inside = np.ones(len(pos), dtype=bool)
    for it in range(iterations):
        cx = np.rint(pos[:, 0]).astype(np.intp)
        cy = np.rint(pos[:, 1]).astype(np.intp)
        vals, cx, cy = dark.gather(cx, cy, dx, dy, radius)
        vals32 = vals.astype(np.float32)
        if it == iterations - 1:
            inside = (cx >= radius) & (cx < dark.w - radius) & (cy >= radius) & (cy < dark.h - radius)
            peak = vals32.max(axis=1)
            mass = np.maximum(vals32 - np.float32(floor), np.float32(0.0)).sum(axis=1)
        # take out a plane fitted to the window's border ring (a shading band crossing it)
        # (element-wise products, not BLAS: small products on BLAS threads cost latency spikes)
        border = vals32[:, ring]
        a0 = (border * ring_pinv[0]).sum(axis=1)
        a1 = (border * ring_pinv[1]).sum(axis=1)
        a2 = (border * ring_pinv[2]).sum(axis=1)
        vals32 = vals32 - (a0[:, None] + a1[:, None] * dxf[None, :] + a2[:, None] * dyf[None, :])
        level = np.maximum(np.float32(floor), np.float32(peak_frac) * vals32.max(axis=1))
        wts = np.maximum(vals32 - level[:, None], np.float32(0.0))
        wsum = wts.sum(axis=1)
        ok = wsum > 1e-6
        safe = np.where(ok, wsum, 1.0)
        pos[:, 0] = np.where(ok, cx + (wts * dxf).sum(axis=1) / safe, pos[:, 0])
        pos[:, 1] = np.where(ok, cy + (wts * dyf).sum(axis=1) / safe, pos[:, 1])
    return pos, mass.astype(np.float64), peak.astype(np.float64), inside


def detect_markers(
    image: NDArray[np.uint8], config: MarkerConfig | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Marker centres (K, 2) px (x, y) and their dark masses (K,) in one frame, without a prior.

    Candidates are local maxima (5 x 5) of the lightly blurred darkness map above
    ``detect_threshold_frac`` of its 99.5th percentile (a marker touching a contact's dark rim band
    stays a separate maximum, where connected components would merge it); their centres are then
    refined by darkness-weighted centroids and near-duplicates merged. Markers
    whose refinement window leaves the image are dropped (only whole markers are kept).
    """
    cfg = config or MarkerConfig()
    img = check_image(image)
    kernel = structuring_square(cfg.closing_kernel_px)
    dark, _, gray = darkness_map(img, kernel)
    problem = image_content_problem(gray)
    if problem:
        raise InputError(f"cannot detect markers: {problem}")
    top = float(np.percentile(dark, 99.5))
    if top < cfg.min_contrast:
        raise InputError(
            f"no markers visible (darkest blobs only {top:.0f} grey levels below background); "
            "check the frame shows the marker grid"
        )
    thr = max(cfg.min_contrast * 0.5, cfg.detect_threshold_frac * top)
    # candidates: local maxima of the lightly blurred darkness (robust to markers touching the
    # dark rim bands of a contact, which merge with them into large connected regions)
    smooth = cv2.GaussianBlur(dark.astype(np.float32), (5, 5), 1.0)
    peaks = (smooth >= cv2.dilate(smooth, np.ones((5, 5), np.uint8))) & (smooth > thr)
    ys, xs = np.nonzero(peaks)
    start = np.column_stack([xs, ys]).astype(np.float64)
    if len(start) == 0:
        raise InputError("no marker-sized dark blobs found; check closing_kernel_px and the frame")
    floor = cfg.weight_floor_frac * top
    pos, mass, peak, inside = _refine_centroids(
        _PaddedMap(dark, cfg.refine_radius_px + 2), start, cfg.refine_radius_px, cfg.refine_iterations, floor
    )
    good = inside & (peak >= cfg.min_contrast) & (mass > 0)
    pos, mass = pos[good], mass[good]
    # merge duplicates (two blobs refined onto one marker)
    if len(pos) > 1:
        order = np.argsort(-mass)
        pos, mass = pos[order], mass[order]
        kept: list[int] = []
        for i in range(len(pos)):
            if all(np.hypot(*(pos[i] - pos[j])) > 2.0 for j in kept[-50:]):
                kept.append(i)
        pos, mass = pos[kept], mass[kept]
        order = np.lexsort((pos[:, 0], pos[:, 1]))
        pos, mass = pos[order], mass[order]
    return pos, mass


@dataclass(frozen=True, eq=False)
class MarkerGrid:
    """The lattice the reference markers lie on.

    ``lattice_ij`` (K, 2) integer grid indices of each kept marker (i along the first basis
    vector, roughly x; j roughly y); ``spacing_px`` the median spacing along i and along j;
    ``sites_px`` every lattice site whose marker would lie whole inside the image (from a
    quadratic fit of position on index, which absorbs lens distortion); ``coverage`` the fraction
    of those sites holding a marker; ``neighbours`` (K, 8) indices of each marker's grid
    neighbours (-1 where none); ``kept`` (N,) which of the input detections lie on the grid.
    """

    lattice_ij: NDArray[np.int64]
    spacing_px: tuple[float, float]
    sites_px: NDArray[np.float64]
    coverage: float
    neighbours: NDArray[np.intp] = field(repr=False)
    kept: NDArray[np.bool_] = field(repr=False)


def _quadratic_design(ij: NDArray[np.float64]) -> NDArray[np.float64]:
    i, j = ij[:, 0], ij[:, 1]
    return np.column_stack([np.ones(len(ij)), i, j, i * i, i * j, j * j])


def fit_grid(
    positions_px: NDArray[np.float64], image_shape: tuple[int, int], margin_px: float = 4.0
) -> MarkerGrid:
    """Assign lattice indices to marker centres by walking the grid from its middle.

    Starting at the marker nearest the centroid, each step looks for a marker near the current
    one plus or minus the local basis vectors (the grid may be rotated, anisotropic and mildly
    distorted). Detections never reached, or landing on an index already taken, are not on the
    grid and are dropped (``kept``). Raises InputError when fewer than 9 markers form a grid.
    """
    pts = np.asarray(positions_px, dtype=np.float64)
    n = len(pts)
    if n < 9:
        raise InputError(f"only {n} markers found; need at least 9 to fit the marker grid")
    diff = pts[None, :, :] - pts[:, None, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    np.fill_diagonal(dist, np.inf)
    s0 = float(np.median(dist.min(axis=1)))
    near = dist < 1.6 * s0
    vec = diff[near]
    ang = np.mod(np.arctan2(vec[:, 1], vec[:, 0]), np.pi / 2)
    theta = float(np.angle(np.mean(np.exp(4j * ang)))) / 4.0
    c, s = np.cos(theta), np.sin(theta)
    rot = vec @ np.array([[c, -s], [s, c]])
    along_x = np.abs(rot[:, 0]) > np.abs(rot[:, 1])
    sx = float(np.median(np.abs(rot[along_x, 0]))) if along_x.any() else s0
    sy = float(np.median(np.abs(rot[~along_x, 1]))) if (~along_x).any() else s0
    base = np.array([[c * sx, s * sx], [-s * sy, c * sy]])
    tol = 0.35 * min(sx, sy)
    ij = np.full((n, 2), np.iinfo(np.int64).min, dtype=np.int64)
    local = np.repeat(base[None], n, axis=0)  # per-marker basis, updated as the walk proceeds
    start = int(np.argmin(np.hypot(*(pts - pts.mean(axis=0)).T)))
    ij[start] = (0, 0)
    taken: dict[tuple[int, int], int] = {(0, 0): start}
    queue = [start]
    unset = np.iinfo(np.int64).min
    head = 0
    while head < len(queue):
        k = queue[head]
        head += 1
        for axis, sign in ((0, 1), (0, -1), (1, 1), (1, -1)):
            guess = pts[k] + sign * local[k, axis]
            dd = np.hypot(*(pts - guess).T)
            m = int(np.argmin(dd))
            if dd[m] > tol or m == k:
                continue
            key = (int(ij[k, 0] + (sign if axis == 0 else 0)), int(ij[k, 1] + (sign if axis == 1 else 0)))
            if ij[m, 0] != unset or key in taken:
                continue
            ij[m] = key
            taken[key] = m
            local[m] = local[k]
            local[m, axis] = sign * (pts[m] - pts[k])
            queue.append(m)
    kept = ij[:, 0] != unset
    if int(kept.sum()) < 9:
        raise InputError(
            "markers do not form a regular grid; check the reference frame shows the marker grid"
        )
    # second pass: detections the walk missed (large local distortion) join the nearest free
    # site of a quadratic index -> position fit
    for _ in range(2):
        design = _quadratic_design(ij[kept].astype(np.float64))
        coef, *_ = np.linalg.lstsq(design, pts[kept], rcond=None)
        lo = ij[kept].min(axis=0) - 1
        hi = ij[kept].max(axis=0) + 1
        gi, gj = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
        cand = np.column_stack([gi.ravel(), gj.ravel()])
        cand_px = _quadratic_design(cand.astype(np.float64)) @ coef
        changed = False
        for m_idx in np.flatnonzero(~kept):
            m = int(m_idx)
            dd = np.hypot(*(cand_px - pts[m]).T)
            q = int(np.argmin(dd))
            key = (int(cand[q, 0]), int(cand[q, 1]))
            if dd[q] < 0.45 * min(sx, sy) and key not in taken:
                ij[m] = key
                taken[key] = int(m)
                kept[m] = True
                changed = True
        if not changed:
            break
    kpts = pts[kept]
    kij = ij[kept]
    design = _quadratic_design(kij.astype(np.float64))
    coef, *_ = np.linalg.lstsq(design, kpts, rcond=None)
    resid = np.hypot(*(design @ coef - kpts).T)
    if float(np.median(resid)) > 0.25 * min(sx, sy):
        raise InputError("markers do not lie on a regular grid; check the reference frame has little contact")
    h, w = image_shape
    lo = kij.min(axis=0) - 2
    hi = kij.max(axis=0) + 2
    gi, gj = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
    grid_ij = np.column_stack([gi.ravel(), gj.ravel()]).astype(np.float64)
    sites = _quadratic_design(grid_ij) @ coef
    inside = (
        (sites[:, 0] >= margin_px)
        & (sites[:, 0] <= w - 1 - margin_px)
        & (sites[:, 1] >= margin_px)
        & (sites[:, 1] <= h - 1 - margin_px)
    )
    site_keys = {(int(a), int(b)) for a, b in grid_ij[inside]}
    have = {(int(a), int(b)) for a, b in kij}
    coverage = len(site_keys & have) / max(1, len(site_keys))
    # neighbours by lattice index (8-neighbourhood)
    index_of = {(int(a), int(b)): q for q, (a, b) in enumerate(kij)}
    neighbours = np.full((len(kij), 8), -1, dtype=np.intp)
    for q, (a, b) in enumerate(kij):
        found = [
            index_of[(int(a) + da, int(b) + db)]
            for da in (-1, 0, 1)
            for db in (-1, 0, 1)
            if (da or db) and (int(a) + da, int(b) + db) in index_of
        ]
        neighbours[q, : len(found)] = found
    spacing = (
        float(np.median(np.hypot(*local[kept, 0].T))),
        float(np.median(np.hypot(*local[kept, 1].T))),
    )
    return MarkerGrid(
        lattice_ij=kij,
        spacing_px=spacing,
        sites_px=sites[inside],
        coverage=float(coverage),
        neighbours=neighbours,
        kept=kept,
    )


def marker_signal_px(displacement_px: NDArray[np.floating], valid: NDArray[np.bool_]) -> float:
    """d: the length of the sum of the valid markers' displacement vectors (px)."""
    if not np.any(valid):
        return 0.0
    total = np.asarray(displacement_px, dtype=np.float64)[valid].sum(axis=0)
    return float(np.hypot(total[0], total[1]))


@dataclass(frozen=True, eq=False)
class MarkerTracking:
    """Result of tracking one frame.

    ``positions_px`` (K, 2) current centres (x, y); ``displacement_px`` (K, 2) from the reference;
    ``valid`` (K,) per-marker validity; ``marker_signal_px`` d over valid markers;
    ``ok`` False when tracking is lost (then ``reason`` says why and d must not be used).
    """

    positions_px: NDArray[np.float64]
    displacement_px: NDArray[np.float64]
    valid: NDArray[np.bool_]
    marker_signal_px: float
    ok: bool = True
    reason: str = ""

    @property
    def valid_fraction(self) -> float:
        """Fraction of the reference markers tracked validly in this frame."""
        return float(np.mean(self.valid)) if len(self.valid) else 0.0


class MarkerTracker:
    """Follows the reference frame's markers through a sequence of frames.

    Call :meth:`reset` with a no-contact frame (or any frame with a visible grid), then
    :meth:`track` with each new frame in order. Each marker is searched for in a window of
    ``search_radius_frac`` x spacing around its last valid position (coarse: the darkest pixel of
    a lightly blurred darkness map), then refined by mean-shift centroids. Invalid markers keep
    their last valid position as the prediction, so they are re-acquired when they reappear.
    """

    def __init__(self, config: MarkerConfig | None = None) -> None:
        self.config = config or MarkerConfig()
        k = self.config.closing_kernel_px
        self._kernel = structuring_square(k)
        self._shape: tuple[int, int] | None = None
        self.reference_px = np.zeros((0, 2))
        self.reference_mass = np.zeros(0)
        self.grid: MarkerGrid | None = None
        self._last_px = np.zeros((0, 2))
        self._search_offsets: tuple[NDArray[np.intp], NDArray[np.intp]] = _window_offsets(1)
        self._floor = 0.0

    @property
    def image_shape(self) -> tuple[int, int] | None:
        """(H, W) of the reference frame, None before :meth:`reset`."""
        return self._shape

    @property
    def n_markers(self) -> int:
        """Number of markers found in the reference frame."""
        return len(self.reference_px)

    def reset(self, reference_image: NDArray[np.uint8]) -> MarkerGrid:
        """Detect the grid in ``reference_image`` and start tracking from it."""
        img = check_image(reference_image, what="reference image")
        pos, mass = detect_markers(img, self.config)
        grid = fit_grid(pos, img.shape[:2], margin_px=float(self.config.refine_radius_px) + 1.5)
        pos, mass = pos[grid.kept], mass[grid.kept]
        dark, _, _ = darkness_map(img, self._kernel)
        top = float(np.percentile(dark, 99.5))
        self._floor = self.config.weight_floor_frac * top
        self._shape = (int(img.shape[0]), int(img.shape[1]))
        self.reference_px = pos
        self.reference_mass = mass
        self.grid = grid
        self._last_px = pos.copy()
        # coarse search on the darkness map at half resolution (4x fewer pixels to look at)
        radius = max(2, int(self.config.search_radius_frac * min(grid.spacing_px) / 2.0))
        self._search_offsets = _window_offsets(radius)
        return grid

    def track(self, image: NDArray[np.uint8], *, raise_on_lost: bool = False) -> MarkerTracking:
        """Track every reference marker into ``image``; see :class:`MarkerTracking`.

        A frame with lost tracking returns ``ok=False`` (or raises TrackingLostError when
        ``raise_on_lost``); the tracker then keeps its previous positions.
        """
        if self._shape is None:
            raise InputError("MarkerTracker.track() called before reset(); pass a reference frame first")
        img = check_image(image, self._shape)
        dark, _, gray = darkness_map(img, self._kernel)
        return self.track_darkness(dark, gray, raise_on_lost=raise_on_lost)

    def track_darkness(
        self, dark: NDArray[np.uint8], gray: NDArray[np.uint8], *, raise_on_lost: bool = False
    ) -> MarkerTracking:
        """Track from a precomputed darkness map (see :func:`darkness_map`) and grey image."""
        if self._shape is None or self.grid is None:
            raise InputError("MarkerTracker used before reset(); pass a reference frame first")
        cfg = self.config
        problem = image_content_problem(gray)
        if problem:
            return self._lost(problem, raise_on_lost)
        h, w = self._shape
        dx, dy = self._search_offsets
        radius = int(dx.max())
        half = _PaddedMap(
            as_u8(cv2.resize(dark, ((w + 1) // 2, (h + 1) // 2), interpolation=cv2.INTER_AREA)), radius + 1
        )
        cx = np.rint((self._last_px[:, 0] - 0.5) / 2.0).astype(np.intp)
        cy = np.rint((self._last_px[:, 1] - 0.5) / 2.0).astype(np.intp)
        vals, cx, cy = half.gather(cx, cy, dx, dy, radius)
        best = np.argmax(vals, axis=1)
        start = np.column_stack([2 * (cx + dx[best]) + 0.5, 2 * (cy + dy[best]) + 0.5])
        pad = cfg.refine_radius_px + 2
        pos, mass, peak, inside = _refine_centroids(
            _PaddedMap(dark, pad),
            start,
            cfg.refine_radius_px,
            cfg.refine_iterations,
            self._floor,
            cfg.core_frac,
        )
        disp = pos - self.reference_px
        margin = cfg.edge_margin_px
        in_view = (pos[:, 0] >= margin) & (pos[:, 0] <= w - 1 - margin)
        in_view &= (pos[:, 1] >= margin) & (pos[:, 1] <= h - 1 - margin)
        valid = inside & in_view & (mass >= cfg.min_mass_ratio * self.reference_mass)
        valid &= peak >= 0.5 * cfg.min_contrast
        valid &= self._consistent(disp, valid)
        frac = float(np.mean(valid))
        if frac < cfg.min_valid_fraction:
            return self._lost(
                f"tracking lost: only {100 * frac:.0f}% of markers tracked "
                f"(need {100 * cfg.min_valid_fraction:.0f}%)",
                raise_on_lost,
            )
        self._last_px = np.where(valid[:, None], pos, self._last_px)
        pos = np.where(valid[:, None], pos, self._last_px)
        disp = pos - self.reference_px
        return MarkerTracking(
            positions_px=pos,
            displacement_px=disp,
            valid=valid,
            marker_signal_px=marker_signal_px(disp, valid),
        )

    def _consistent(self, disp: NDArray[np.float64], valid: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Markers whose displacement agrees with the (lower) median of their valid grid neighbours."""
        assert self.grid is not None
        nb = self.grid.neighbours
        has = nb >= 0
        nb_safe = np.where(has, nb, 0)
        nb_ok = has & valid[nb_safe]
        count = nb_ok.sum(axis=1)
        mid = np.maximum(count - 1, 0) // 2
        rows = np.arange(len(nb))
        med = np.empty_like(disp)
        for axis in range(2):
            vals = np.where(nb_ok, disp[nb_safe, axis], np.inf)
            vals.sort(axis=1)
            med[:, axis] = vals[rows, mid]
        dev = np.hypot(disp[:, 0] - med[:, 0], disp[:, 1] - med[:, 1])
        tol = self.config.outlier_frac * min(self.grid.spacing_px)
        return np.asarray((count < 2) | (dev <= tol), dtype=bool)

    def _lost(self, reason: str, raise_on_lost: bool) -> MarkerTracking:
        if raise_on_lost:
            raise TrackingLostError(reason)
        k = len(self.reference_px)
        return MarkerTracking(
            positions_px=self._last_px.copy(),
            displacement_px=self._last_px - self.reference_px,
            valid=np.zeros(k, dtype=bool),
            marker_signal_px=float("nan"),
            ok=False,
            reason=reason,
        )
