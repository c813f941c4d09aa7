"""Depth reconstruction: colour -> surface gradient (calibrated) -> depth by Poisson integration.

A GelSight pixel's colour encodes the slope of the gel surface under it (three coloured lights
from three sides), not its depth. We learn the colour -> gradient map from presses of a ball of
known radius, as GelSight users do: inside the contact circle the gel takes the ball's shape, so
every pixel's true gradient is known from the sphere geometry. The map is a small polynomial in
the marker-free colour change relative to the no-contact reference, fitted by least squares.
Depth then follows by solving the Poisson equation lap(z) = div(g) with z = 0 on the image
border, diagonalised by the type-I discrete sine transform (exact for the 5-point Laplacian).
Markers are removed from the colour before the map (``cv2.inpaint`` or a closing), so they do
not leave pits in the depth. :func:`simulated_calibration` calibrates the simulated sensor the
same way, from :data:`CALIBRATION_PRESSES` of a ball rendered at known depth.

Symbols (paper / GelSight literature -> code -> unit):
    I(x, y), I_0(x, y)      -> ``image``, ``reference``                 grey levels 0-255
    colour change           -> ``colour_features``                      1 (per channel)
    g = (dz/dx, dz/dy)      -> ``gx``, ``gy``                           1 (px/px = mm/mm)
    z (indentation)         -> ``depth_mm``                             mm, positive into the gel
    R (ball radius)         -> ``ball_radius_mm``                       mm
    a (contact radius)      -> ``contact_radius_px``                    px
    s (pixel pitch)         -> ``mm_per_px``                            mm/px
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import combinations_with_replacement
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import scipy.fft
from numpy.typing import NDArray

from letac.config import atomic_write_bytes
from letac.errors import DataError, InputError
from letac.outputs import claim_output_files
from letac.tactile.contact import (
    ContactConfig,
    apply_morphology,
    difference_image,
    marker_mask,
    remove_markers,
)
from letac.tactile.markers import as_u8, check_image
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec

__all__ = [
    "CALIBRATION_BALL_MM",
    "CALIBRATION_PRESSES",
    "CALIBRATION_VERSION",
    "BallPress",
    "DepthCalibration",
    "DepthReconstructor",
    "ball_press_patch",
    "calibrate_from_ball_presses",
    "locate_ball_press",
    "poisson_integrate",
    "simulated_calibration",
    "sphere_gradients",
]

CALIBRATION_VERSION = 1
ColourFeature = Literal["difference", "ratio"]


def _poly_terms(features: NDArray[np.float32], degree: int) -> NDArray[np.float32]:
    """All monomials of the columns of ``features`` (N, 3) up to ``degree`` (N, n_terms)."""
    n, m = features.shape
    combos = [c for d in range(1, degree + 1) for c in combinations_with_replacement(range(m), d)]
    out = np.empty((n, 1 + len(combos)), dtype=np.float32)
    out[:, 0] = 1.0
    col: dict[tuple[int, ...], int] = {(): 0}
    for k, combo in enumerate(combos, start=1):
        # each monomial is a lower one times one more feature (combos come in degree order)
        lower = int(col[combo[:-1]])
        np.multiply(out[:, lower], features[:, int(combo[-1])], out=out[:, k])
        col[combo] = k
    return out


def colour_features(
    clean: NDArray[np.uint8], clean_reference: NDArray[np.uint8], kind: ColourFeature
) -> NDArray[np.float32]:
    """Per-pixel colour change (H*W, 3) of a marker-free frame against the marker-free reference."""
    img = clean.reshape(-1, 3).astype(np.float32)
    ref = clean_reference.reshape(-1, 3).astype(np.float32)
    if kind == "ratio":
        return np.asarray(img / np.maximum(ref, np.float32(1.0)) - np.float32(1.0), dtype=np.float32)
    return np.asarray((img - ref) / np.float32(255.0), dtype=np.float32)


@dataclass(frozen=True, eq=False)
class DepthCalibration:
    """A fitted colour -> gradient map for one sensor size.

    ``coef_gx``/``coef_gy`` (n_terms,) weigh the monomials of the colour change up to ``degree``;
    ``image_shape`` (H, W) and ``mm_per_px`` tie it to one sensor; ``fit_rmse`` is the gradient
    RMS error on the calibration pixels; ``n_presses`` how many presses it came from.
    """

    image_shape: tuple[int, int]
    mm_per_px: float
    degree: int
    colour_feature: ColourFeature
    coef_gx: NDArray[np.float64]
    coef_gy: NDArray[np.float64]
    fit_rmse: float
    n_presses: int
    marker_removal: Literal["closing", "inpaint"] = "inpaint"

    def gradients(self, features: NDArray[np.float32]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(gx, gy) for colour-change rows ``features`` (N, 3)."""
        terms = _poly_terms(features, self.degree)
        gx = terms @ self.coef_gx.astype(np.float32)
        gy = terms @ self.coef_gy.astype(np.float32)
        return gx, gy

    def check_shape(self, shape: tuple[int, int]) -> None:
        """Raise InputError unless frames of (H, W) ``shape`` match this calibration."""
        if tuple(shape) != tuple(self.image_shape):
            raise InputError(
                f"depth calibration is for {self.image_shape[0]}x{self.image_shape[1]} frames but these are "
                f"{shape[0]}x{shape[1]}; recalibrate this sensor with `letac tactile calibrate`"
            )

    def save(self, path: str | os.PathLike[str], *, force: bool = False) -> None:
        """Write the calibration to an ``.npz`` file atomically; refuse to overwrite without ``force``."""
        p = Path(path)
        claim_output_files(p, force=force)
        meta = {
            "version": CALIBRATION_VERSION,
            "kind": "letac-depth-calibration",
            "image_shape": list(self.image_shape),
            "mm_per_px": self.mm_per_px,
            "degree": self.degree,
            "colour_feature": self.colour_feature,
            "fit_rmse": self.fit_rmse,
            "n_presses": self.n_presses,
            "marker_removal": self.marker_removal,
        }
        buf = io.BytesIO()
        np.savez(buf, meta=np.array(json.dumps(meta)), coef_gx=self.coef_gx, coef_gy=self.coef_gy)
        atomic_write_bytes(p, buf.getvalue())

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], *, expected_shape: tuple[int, int] | None = None
    ) -> DepthCalibration:
        """Read a calibration written by :meth:`save`; refuse foreign files and other sensor sizes."""
        p = Path(path)
        if not p.is_file():
            raise DataError(f"depth calibration {p} not found; create one with `letac tactile calibrate`")
        try:
            with np.load(p, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                coef_gx = np.asarray(data["coef_gx"], dtype=np.float64)
                coef_gy = np.asarray(data["coef_gy"], dtype=np.float64)
        except (OSError, ValueError, KeyError) as exc:
            raise DataError(f"{p} is not a letac depth calibration ({exc}); recreate it") from exc
        if meta.get("kind") != "letac-depth-calibration" or meta.get("version") != CALIBRATION_VERSION:
            raise DataError(
                f"{p} is not a version-{CALIBRATION_VERSION} letac depth calibration; recreate it"
            )
        n_terms = _poly_terms(np.zeros((1, 3), np.float32), int(meta["degree"])).shape[1]
        if coef_gx.shape != (n_terms,) or coef_gy.shape != (n_terms,):
            raise DataError(f"{p} has coefficients of the wrong size; recreate it")
        calib = cls(
            image_shape=(int(meta["image_shape"][0]), int(meta["image_shape"][1])),
            mm_per_px=float(meta["mm_per_px"]),
            degree=int(meta["degree"]),
            colour_feature=meta["colour_feature"],
            coef_gx=coef_gx,
            coef_gy=coef_gy,
            fit_rmse=float(meta["fit_rmse"]),
            n_presses=int(meta["n_presses"]),
            marker_removal=meta.get("marker_removal", "inpaint"),
        )
        if expected_shape is not None:
            calib.check_shape(expected_shape)
        return calib


@dataclass(frozen=True, eq=False)
class BallPress:
    """One calibration press: a frame of a ball of ``ball_radius_mm`` pressed into the gel.

    ``center_px`` (x, y) and ``contact_radius_px`` a locate the contact circle (from
    :func:`locate_ball_press` on real frames, or from the simulator).
    """

    image: NDArray[np.uint8]
    center_px: tuple[float, float]
    contact_radius_px: float
    ball_radius_mm: float


def sphere_gradients(
    shape: tuple[int, int], center_px: tuple[float, float], contact_radius_px: float, ball_radius_px: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Depth (px), its gradients and the contact mask of a rigid ball pressed to contact radius a.

    z(r) = sqrt(R^2 - r^2) - sqrt(R^2 - a^2) inside r < a (positive into the gel), 0 outside.
    """
    h, w = shape
    if not 0 < contact_radius_px < ball_radius_px:
        raise InputError("contact radius must be positive and smaller than the ball radius")
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    dx = xs - center_px[0]
    dy = ys - center_px[1]
    r2 = dx * dx + dy * dy
    inside = r2 < contact_radius_px**2
    root = np.sqrt(np.maximum(ball_radius_px**2 - r2, 1e-9))
    z = np.where(inside, root - np.sqrt(ball_radius_px**2 - contact_radius_px**2), 0.0)
    gx = np.where(inside, -dx / root, 0.0)
    gy = np.where(inside, -dy / root, 0.0)
    return z, gx, gy, inside


def locate_ball_press(
    image: NDArray[np.uint8],
    reference: NDArray[np.uint8],
    ball_radius_mm: float,
    config: ContactConfig | None = None,
) -> BallPress:
    """Find the contact circle of a ball press from the difference image (largest blob, filled).

    The difference image is thresholded at its median plus 5 robust standard deviations (MAD),
    so the threshold follows the sensor's noise; the circle's centre is the mask centroid and its
    radius sqrt(area / pi) (a few px too large, since the gel skirt around the contact also
    slopes; :func:`calibrate_from_ball_presses` uses only the inner part of the circle). A press
    whose mask touches the image border or is tiny is refused (the ball must sit inside the view).
    """
    cfg = config or ContactConfig(marker_removal="closing")
    diff = difference_image(image, reference, cfg).astype(np.float64)
    med = float(np.median(diff))
    mad = float(np.median(np.abs(diff - med)))
    threshold = med + 5.0 * 1.4826 * max(mad, 0.5)
    mask = apply_morphology(diff > threshold, replace(cfg.morphology, keep_largest=True))
    area = int(mask.sum())
    if area < 50:
        raise InputError("no ball press visible in the calibration frame; press the ball harder")
    if mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
        raise InputError("the ball press touches the image border; press nearer the middle of the gel")
    ys, xs = np.nonzero(mask)
    return BallPress(
        image=image,
        center_px=(float(xs.mean()), float(ys.mean())),
        contact_radius_px=float(np.sqrt(area / np.pi)),
        ball_radius_mm=ball_radius_mm,
    )


def _clean(image: NDArray[np.uint8], method: Literal["closing", "inpaint"]) -> NDArray[np.uint8]:
    return remove_markers(image, method)


def calibrate_from_ball_presses(
    reference: NDArray[np.uint8],
    presses: Sequence[BallPress],
    mm_per_px: float,
    *,
    degree: int = 3,
    colour_feature: ColourFeature = "difference",
    marker_removal: Literal["closing", "inpaint"] = "closing",
    inner_fraction: float = 0.8,
    flat_frames: Sequence[NDArray[np.uint8]] = (),
    ridge: float = 1e-6,
) -> DepthCalibration:
    """Fit the colour -> gradient polynomial to ball presses (see the module docstring).

    Pixels inside ``inner_fraction`` of each contact radius, off the markers, give (colour
    change, sphere gradient) pairs; ``flat_frames`` (other no-contact frames) and the press
    frames' pixels far outside the contact add zero-gradient pairs that pin the map's origin.
    """
    ref = check_image(reference, what="reference image")
    shape = (int(ref.shape[0]), int(ref.shape[1]))
    if not presses:
        raise InputError("need at least one ball press to calibrate")
    if not mm_per_px > 0:
        raise InputError("mm_per_px must be > 0")
    ref_clean = _clean(ref, marker_removal)
    ref_markers = marker_mask(ref) > 0
    feats: list[NDArray[np.float32]] = []
    targets: list[NDArray[np.float64]] = []
    for press in presses:
        img = check_image(press.image, shape, what="calibration press")
        ball_px = press.ball_radius_mm / mm_per_px
        _, gx, gy, _ = sphere_gradients(shape, press.center_px, press.contact_radius_px, ball_px)
        ys, xs = np.mgrid[0 : shape[0], 0 : shape[1]]
        r = np.hypot(xs - press.center_px[0], ys - press.center_px[1])
        off_markers = ~(ref_markers | (marker_mask(img) > 0))
        use_in = (r < inner_fraction * press.contact_radius_px) & off_markers
        use_out = (r > 2.5 * press.contact_radius_px) & off_markers
        f = colour_features(_clean(img, marker_removal), ref_clean, colour_feature)
        sel = use_in.ravel()
        feats.append(f[sel])
        targets.append(np.column_stack([gx.ravel()[sel], gy.ravel()[sel]]))
        sel_out = use_out.ravel()
        step = max(1, int(sel_out.sum()) // max(1, int(sel.sum())))
        idx = np.flatnonzero(sel_out)[::step]
        feats.append(f[idx])
        targets.append(np.zeros((len(idx), 2)))
    for flat in flat_frames:
        img = check_image(flat, shape, what="flat frame")
        f = colour_features(_clean(img, marker_removal), ref_clean, colour_feature)
        idx = np.flatnonzero(~ref_markers.ravel())[::7]
        feats.append(f[idx])
        targets.append(np.zeros((len(idx), 2)))
    X = _poly_terms(np.concatenate(feats), degree).astype(np.float64)
    Y = np.concatenate(targets)
    if len(X) < 4 * X.shape[1]:
        raise InputError("too few calibration pixels; press the ball deeper or use more presses")
    gram = X.T @ X + ridge * len(X) * np.eye(X.shape[1])
    coef = np.linalg.solve(gram, X.T @ Y)
    fit_rmse = float(np.sqrt(np.mean((X @ coef - Y) ** 2)))
    return DepthCalibration(
        image_shape=shape,
        mm_per_px=float(mm_per_px),
        degree=degree,
        colour_feature=colour_feature,
        coef_gx=np.asarray(coef[:, 0], dtype=np.float64),
        coef_gy=np.asarray(coef[:, 1], dtype=np.float64),
        fit_rmse=fit_rmse,
        n_presses=len(presses),
        marker_removal=marker_removal,
    )


#: (centre mm, depth mm) of the calibration presses of a ball; all well inside the view.
CALIBRATION_PRESSES = (
    ((0.0, 0.0), 0.3),
    ((-3.0, -1.5), 0.5),
    ((3.0, 1.5), 0.4),
    ((2.0, -2.0), 0.25),
    ((-2.0, 2.0), 0.6),
    ((4.0, -1.0), 0.45),
    ((-4.0, 1.0), 0.35),
)


#: Radius of the calibration ball, mm.
CALIBRATION_BALL_MM = 4.0


def ball_press_patch(
    radius_mm: float, depth_mm: float, center_mm: tuple[float, float] = (0.0, 0.0)
) -> ContactPatch:
    """A rigid ball pressed ``depth_mm`` into the gel (conformity 0: the gel takes its shape)."""
    return ContactPatch(
        surface=SurfaceSpec(kind=SurfaceKind.SPHERE, radius_mm=radius_mm),
        gel_depth_mm=depth_mm,
        squeeze_mm=depth_mm,
        conformity=0.0,
        center_mm=center_mm,
    )


def simulated_calibration(renderer: Any, ball_radius_mm: float = CALIBRATION_BALL_MM) -> DepthCalibration:
    """Calibrate the simulated sensor as a user would a real one: seven presses of a ball of
    ``ball_radius_mm`` at known depth, contact circles located in the images."""
    ref = renderer.reference_frame().image
    presses = [
        locate_ball_press(
            renderer.render(ball_press_patch(ball_radius_mm, d, c), seq=i + 1).image, ref, ball_radius_mm
        )
        for i, (c, d) in enumerate(CALIBRATION_PRESSES)
    ]
    flat = renderer.render(None, seq=len(CALIBRATION_PRESSES) + 2).image
    return calibrate_from_ball_presses(ref, presses, renderer.config.mm_per_px, flat_frames=[flat])


def poisson_integrate(gx: NDArray[np.floating], gy: NDArray[np.floating]) -> NDArray[np.floating]:
    """Height z (H, W) whose forward-difference gradients best match (gx, gy) in least squares.

    Solves lap(z) = d(gx)/dx + d(gy)/dy (backward differences of the forward-difference
    gradient field, i.e. the 5-point Laplacian: the normal equations) with the type-I DST, with
    z = 0 one or two pixels outside the image (see the padding note below). float32 in, float32
    out (about twice as fast); anything else is computed in float64.
    """
    dtype = (
        np.float32
        if (np.asarray(gx).dtype == np.float32 and np.asarray(gy).dtype == np.float32)
        else np.float64
    )
    gx = np.asarray(gx, dtype=dtype)
    gy = np.asarray(gy, dtype=dtype)
    if gx.shape != gy.shape or gx.ndim != 2:
        raise InputError(f"gradient fields must be 2-D and of one shape, got {gx.shape} and {gy.shape}")
    if not (np.all(np.isfinite(gx)) and np.all(np.isfinite(gy))):
        raise InputError("gradient fields hold NaN or inf")
    h, w = gx.shape
    # Embed the field in a slightly larger grid of flat gel (zero gradient) whose interior sizes
    # make the DST (an FFT of length 2 (n + 1)) factor into 2, 3 and 5; z = 0 on that grid's
    # border, a pixel or two outside the image. The slopes out of the last column and row
    # (forward differences to pixels outside the image) are unknown and taken as flat.
    hp, wp = _fast_dst_size(h) + 2, _fast_dst_size(w) + 2
    top, left = (hp - h) // 2, (wp - w) // 2
    gxp = np.zeros((hp, wp), dtype=dtype)
    gyp = np.zeros((hp, wp), dtype=dtype)
    gxp[top : top + h, left : left + w - 1] = gx[:, :-1]
    gyp[top : top + h - 1, left : left + w] = gy[:-1, :]
    div = np.zeros((hp, wp), dtype=dtype)
    div[:, 1:] += gxp[:, 1:] - gxp[:, :-1]
    div[1:, :] += gyp[1:, :] - gyp[:-1, :]
    ny, nx = hp - 2, wp - 2
    coeffs = scipy.fft.dstn(div[1:-1, 1:-1], type=1, workers=1)
    z_int = scipy.fft.idstn(coeffs / _laplacian_eigenvalues(ny, nx).astype(dtype), type=1, workers=1)
    return np.ascontiguousarray(z_int[top - 1 : top - 1 + h, left - 1 : left - 1 + w])


def _fast_dst_size(n: int) -> int:
    """The smallest m >= n with m + 1 a product of 2, 3 and 5 (fast type-I DST length)."""
    m = n
    while True:
        k = m + 1
        for p in (2, 3, 5):
            while k % p == 0:
                k //= p
        if k == 1:
            return m
        m += 1


_EIGEN: dict[tuple[int, int], NDArray[np.float64]] = {}


def _laplacian_eigenvalues(ny: int, nx: int) -> NDArray[np.float64]:
    """Eigenvalues of the 5-point Laplacian with zero Dirichlet border on an ny x nx interior (cached)."""
    lam = _EIGEN.get((ny, nx))
    if lam is None:
        ky = np.arange(1, ny + 1)
        kx = np.arange(1, nx + 1)
        lam = (2 * np.cos(np.pi * ky / (ny + 1)) - 2)[:, None] + (2 * np.cos(np.pi * kx / (nx + 1)) - 2)[
            None, :
        ]
        _EIGEN[(ny, nx)] = lam
    return lam


class DepthReconstructor:
    """Depth maps (mm) of frames from one sensor, given its calibration and a no-contact reference."""

    def __init__(
        self, calibration: DepthCalibration, reference_image: NDArray[np.uint8], *, downsample: int = 1
    ) -> None:
        """``downsample`` 2 or 4 computes gradients and depth on a coarser grid (4 or 16 times
        fewer pixels, for streaming) and returns the depth map at full size."""
        ref = check_image(reference_image, what="reference image")
        calibration.check_shape((int(ref.shape[0]), int(ref.shape[1])))
        if downsample not in (1, 2, 4):
            raise InputError("downsample must be 1, 2 or 4")
        self.calibration = calibration
        self._shape = (int(ref.shape[0]), int(ref.shape[1]))
        self._ds = downsample
        h, w = self._shape
        self._small = (-(-h // downsample), -(-w // downsample))
        self._ref_clean = self._shrink(_clean(ref, calibration.marker_removal))

    def _shrink(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        if self._ds == 1:
            return image
        return as_u8(cv2.resize(image, (self._small[1], self._small[0]), interpolation=cv2.INTER_AREA))

    def gradients(self, image: NDArray[np.uint8]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(gx, gy) maps of one frame on the (possibly coarser) working grid, per full-size pixel."""
        img = check_image(image, self._shape)
        f = colour_features(
            self._shrink(_clean(img, self.calibration.marker_removal)),
            self._ref_clean,
            self.calibration.colour_feature,
        )
        gx, gy = self.calibration.gradients(f)
        return gx.reshape(self._small), gy.reshape(self._small)

    def depth_mm(self, image: NDArray[np.uint8]) -> NDArray[np.float32]:
        """Indentation map (H, W) in mm, positive into the gel (about 0 at the image border)."""
        gx, gy = self.gradients(image)
        # one coarse pixel spans ``ds`` full-size pixels: the height step is ds times the slope
        z_mm = np.asarray(poisson_integrate(gx, gy), dtype=np.float32)
        z_mm *= np.float32(self._ds * self.calibration.mm_per_px)
        if self._ds > 1:
            size = (self._shape[1], self._shape[0])
            z_mm = np.asarray(cv2.resize(z_mm, size, interpolation=cv2.INTER_LINEAR), dtype=np.float32)
        return z_mm
