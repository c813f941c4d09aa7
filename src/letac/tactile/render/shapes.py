"""Object surface geometry for the GelSight renderer: height maps of the surfaces that press the gel.

Every shape is described in its own frame (u along the shape's axis / box edge, v across it, both
in mm from the contact centre) by a height h(u, v) >= 0 in mm above its lowest point, the point
that touches the gel first. The renderer turns the height into gel indentation with the
springs-in-series rule of :mod:`letac.tactile.render`.

Symbol table (DESIGN.md section 6; the paper does not name these):

=================  ====================  ====
symbol             code name             unit
=================  ====================  ====
R                  ``radius_mm``         mm
R2                 ``radius2_mm``        mm
(L_x, L_y)         ``size_mm``           mm
f                  ``fillet_mm``         mm
theta              ``axis_deg``          deg
A_t                ``texture_amplitude_mm``  mm (RMS of the texture height)
lambda_t           ``texture_wavelength_mm`` mm
delta              ``approach_mm``       mm (total approach = ContactPatch.squeeze_mm)
h(u, v)            ``height_mm``         mm
=================  ====================  ====
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.types import SurfaceKind, SurfaceSpec

__all__ = [
    "footprint_half_extent_mm",
    "surface_height_mm",
    "texture_fill_mm",
    "texture_patch_mm",
]

#: Slope (mm/mm) of the wall beyond a box edge or the end of a cylinder: effectively vertical.
_WALL_SLOPE = 8.0

_PLANE_CACHE: dict[tuple[int, float, float, int, int], NDArray[np.float32]] = {}


def _fillet_profile_mm(excess_mm: NDArray[Any], fillet_mm: float) -> NDArray[np.float32]:
    """Height of a rounded edge at distance ``excess_mm`` past the start of the rounding.

    Inside the flat face (excess <= 0) the height is 0; over the fillet a circular arc of radius
    ``fillet_mm``; beyond it a near-vertical wall.
    """
    e = np.maximum(excess_mm, 0.0)
    if fillet_mm <= 0.0:
        return (e * _WALL_SLOPE).astype(np.float32)
    inside = np.minimum(e, fillet_mm)
    arc = fillet_mm - np.sqrt(np.maximum(fillet_mm * fillet_mm - inside * inside, 0.0))
    wall = np.maximum(e - fillet_mm, 0.0) * _WALL_SLOPE
    return (arc + wall).astype(np.float32)


def _round_profile_mm(offset_mm: NDArray[np.float32], radius_mm: float) -> NDArray[np.float32]:
    """Height of a circular section of radius ``radius_mm`` at lateral offset ``offset_mm``."""
    r2 = radius_mm * radius_mm
    o2 = offset_mm * offset_mm
    cap = radius_mm - np.sqrt(np.maximum(r2 - o2, 0.0))
    beyond = np.maximum(np.abs(offset_mm) - radius_mm, 0.0) * _WALL_SLOPE
    return (cap + beyond).astype(np.float32)


def surface_height_mm(
    spec: SurfaceSpec, u_mm: NDArray[np.float32], v_mm: NDArray[np.float32]
) -> NDArray[np.float32]:
    """Height h(u, v) in mm of the (untextured) surface above its lowest point.

    ``u_mm``/``v_mm`` are broadcastable arrays of coordinates in the shape's frame (u along
    ``axis_deg``). Spheres and cylinders use the exact circular section, ellipsoids the
    paraboloid with curvature radii ``radius_mm`` (along u) and ``radius2_mm`` (along v), boxes
    and flats a face of ``size_mm`` with edges rounded by ``fillet_mm``.
    """
    kind = spec.kind
    if kind is SurfaceKind.SPHERE:
        r = np.sqrt(u_mm * u_mm + v_mm * v_mm)
        return _round_profile_mm(r, spec.radius_mm)
    if kind is SurfaceKind.CYLINDER:
        across = _round_profile_mm(v_mm, spec.radius_mm)
        half_len = 0.5 * spec.size_mm[0]
        fillet = min(spec.fillet_mm, half_len)
        ends = _fillet_profile_mm(np.abs(u_mm) - (half_len - fillet), fillet)
        return (across + ends).astype(np.float32)
    if kind is SurfaceKind.ELLIPSOID:
        h = u_mm * u_mm / (2.0 * spec.radius_mm) + v_mm * v_mm / (2.0 * spec.radius2_mm)
        return np.asarray(h, dtype=np.float32)
    # BOX and FLAT: a flat face with rounded edges and corners.
    hx = 0.5 * spec.size_mm[0]
    hy = 0.5 * spec.size_mm[1]
    fillet = min(spec.fillet_mm, hx, hy)
    ex = np.maximum(np.abs(u_mm) - (hx - fillet), 0.0)
    ey = np.maximum(np.abs(v_mm) - (hy - fillet), 0.0)
    return _fillet_profile_mm(np.sqrt(ex * ex + ey * ey).astype(np.float32), fillet)


def footprint_half_extent_mm(spec: SurfaceSpec, approach_mm: float) -> tuple[float, float]:
    """Half extents (along x, along y of the sensor) of the region where h < ``approach_mm``.

    Includes texture peaks (3 RMS) and the in-plane rotation; used to crop the rendering to a
    bounding box of the contact.
    """
    depth = max(approach_mm, 0.0) + 3.0 * max(spec.texture_amplitude_mm, 0.0)
    kind = spec.kind
    if kind is SurfaceKind.SPHERE:
        d = min(depth, spec.radius_mm)
        a = math.sqrt(max(2.0 * spec.radius_mm * d - d * d, 0.0))
        return a, a
    if kind is SurfaceKind.CYLINDER:
        d = min(depth, spec.radius_mm)
        a_u = 0.5 * spec.size_mm[0]
        a_v = math.sqrt(max(2.0 * spec.radius_mm * d - d * d, 0.0))
    elif kind is SurfaceKind.ELLIPSOID:
        a_u = math.sqrt(2.0 * spec.radius_mm * depth)
        a_v = math.sqrt(2.0 * spec.radius2_mm * depth)
    else:
        a_u = 0.5 * spec.size_mm[0]
        a_v = 0.5 * spec.size_mm[1]
    c = abs(math.cos(math.radians(spec.axis_deg)))
    s = abs(math.sin(math.radians(spec.axis_deg)))
    return c * a_u + s * a_v, s * a_u + c * a_v


def _plane_period_px(wavelength_mm: float, pitch_mm: float) -> int:
    """Period (px) of a texture plane: 16 wavelengths, within [32, 1024] px."""
    return int(min(max(round(16.0 * wavelength_mm / pitch_mm), 32), 1024))


def _texture_plane(seed: int, wavelength_mm: float, pitch_mm: float, min_size_px: int) -> NDArray[np.float32]:
    """A periodic band-limited height field (unit RMS, minimum 0: see below) sampled at
    ``pitch_mm``, tiled to cover ``min_size_px`` plus one period in both directions; cached per
    (seed, wavelength, pitch)."""
    px_per_wavelength = wavelength_mm / pitch_mm
    period = _plane_period_px(wavelength_mm, pitch_mm)
    reps = -(-(min_size_px + 2) // period) + 1
    key = (seed, round(wavelength_mm, 9), round(pitch_mm, 9), period, reps)
    cached = _PLANE_CACHE.get(key)
    if cached is not None:
        return cached
    rng = np.random.default_rng(seed)
    white = rng.standard_normal((period, period))
    freq = np.fft.fftfreq(period)
    radial = np.hypot(freq[:, None], freq[None, :]) * px_per_wavelength
    band = np.exp(-0.5 * ((radial - 1.0) / 0.35) ** 2)
    field = np.real(np.fft.ifft2(np.fft.fft2(white) * band))
    field -= field.mean()
    field /= max(float(field.std()), 1e-12)
    # heights measured down from the highest asperity: the texture's peaks lie on the base
    # surface and its valleys behind it, so a light press touches only the peaks and the gel
    # fills the valleys as the approach grows (before, a zero-mean texture put its peaks up to
    # ~3.5 RMS in front of the surface: the gel was dented by the whole texture at any load)
    field -= field.min()
    plane = np.ascontiguousarray(np.tile(field, (reps, reps)), dtype=np.float32)
    plane.setflags(write=False)
    if len(_PLANE_CACHE) > 64:
        _PLANE_CACHE.clear()
    _PLANE_CACHE[key] = plane
    return plane


_DEPTHS_CACHE: dict[tuple[int, float, float], tuple[NDArray[np.float32], float]] = {}


def _sorted_depths(seed: int, wavelength_mm: float, pitch_mm: float) -> tuple[NDArray[np.float32], float]:
    """One period of a texture plane (unit RMS, behind its peaks) sorted, and its mean; cached
    per (seed, wavelength, pitch), so that a held grasp's fill costs a lookup."""
    key = (seed, round(wavelength_mm, 9), round(pitch_mm, 9))
    cached = _DEPTHS_CACHE.get(key)
    if cached is None:
        period = _plane_period_px(wavelength_mm, pitch_mm)
        plane = _texture_plane(seed, wavelength_mm, pitch_mm, 1)[:period, :period]
        depths = np.sort(plane, axis=None)
        depths.setflags(write=False)
        if len(_DEPTHS_CACHE) > 64:
            _DEPTHS_CACHE.clear()
        cached = _DEPTHS_CACHE[key] = (depths, float(plane.mean()))
    return cached


def texture_fill_mm(spec: SurfaceSpec, pitch_mm: float, contact_fraction: float) -> float:
    """How far (mm) in front of the plane of its peaks a textured surface meets the gel when the
    gel touches ``contact_fraction`` of it (``letac.physics.rough_contact``): the depth behind the
    peaks that so much of the texture lies within (its quantile on the grid of ``pitch_mm``),
    at most the texture's mean depth (about 4 RMS heights), where its mean plane comes to lie
    at the contact's approach: a gel that follows the whole texture."""
    if spec.texture_amplitude_mm <= 0.0 or contact_fraction <= 0.0:
        return 0.0
    depths, mean = _sorted_depths(spec.texture_seed, spec.texture_wavelength_mm, pitch_mm)
    position = min(contact_fraction, 1.0) * (depths.size - 1)
    low = int(position)
    high = min(low + 1, depths.size - 1)
    quantile = float(depths[low]) + (position - low) * float(depths[high] - depths[low])
    return min(quantile, mean) * spec.texture_amplitude_mm


def texture_patch_mm(
    spec: SurfaceSpec, pitch_mm: float, origin_mm: tuple[float, float], shape: tuple[int, int]
) -> NDArray[np.float32]:
    """Texture height (mm) on a pixel grid: pixel (i, j) at ``origin_mm + (j, i) * pitch_mm``.

    ``origin_mm`` is the position of the grid's first pixel in the object's texture frame (the
    sensor axes, moved with the object's slip). The texture is statistically isotropic, so it is
    laid out in sensor axes (it follows the object's translation, not its in-plane rotation);
    bilinear interpolation of a cached periodic plane keeps sub-pixel motion smooth.
    """
    h, w = shape
    plane = _texture_plane(spec.texture_seed, spec.texture_wavelength_mm, pitch_mm, max(h, w))
    n = _plane_period_px(spec.texture_wavelength_mm, pitch_mm)
    ox = math.fmod(origin_mm[0] / pitch_mm, n)
    oy = math.fmod(origin_mm[1] / pitch_mm, n)
    ox += n if ox < 0 else 0.0
    oy += n if oy < 0 else 0.0
    ix, iy = int(ox), int(oy)
    fx, fy = np.float32(ox - ix), np.float32(oy - iy)
    sub = plane[iy : iy + h + 1, ix : ix + w + 1]
    top = sub[:-1, :-1] + fx * (sub[:-1, 1:] - sub[:-1, :-1])
    bottom = sub[1:, :-1] + fx * (sub[1:, 1:] - sub[1:, :-1])
    out = top + fy * (bottom - top)
    out *= np.float32(spec.texture_amplitude_mm)
    return np.asarray(out, dtype=np.float32)
