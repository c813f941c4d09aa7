"""Static optics of the simulated GelSight: three-light shading table, background, marker stamps.

Everything here is computed once per renderer (per domain-randomised configuration) and reused
for every frame, so the per-frame work is table look-ups.

Photometric model (why a pixel's colour encodes slope, not depth; DESIGN.md section 6): the gel's
reflective skin is lit by three coloured lights from the sides at a low elevation; a surface
element with unit normal n reflects I = sum_k c_k max(0, n . l_k) (Lambertian). A flat surface,
pressed or not, has the same normal and so the same colour; only slopes change it.

Symbol table:

=============  ==========================  =========================================
symbol         code name                   unit
=============  ==========================  =========================================
z(x, y)        (gel surface height)        mm (negative into the gel)
g = grad z     ``slope_x``, ``slope_y``    mm/mm
n              (normal, from g)            -
l_k            ``Light`` azimuth/elev.     deg
c_k            ``Light.rgb_dn``            DN (8-bit digital numbers) per unit n.l
J              ``colour_response_dn``      DN per unit slope, (3, 2): d colour / d g at g = 0
r_m            ``radius_mm``               mm (marker radius)
=============  ==========================  =========================================

To first order in the slope, n . l_k = l_kz - g . l_k,xy (n = (-g, 1) / |(-g, 1)|), so a light
adds ``-c_k cos(elev_k) (cos az_k, sin az_k)`` to J: the colour change of a pixel is J g. A real
sensor's J is what ``letac sensor calibrate`` measures inside a flat block's imprint on a domed
pad (the flattened dome's slopes are known there); :func:`channel_lights` gives the one light
per colour channel (as a GelSight's red, green and blue LEDs light its gel from their own sides)
that has exactly that J, at the default ring's elevation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CHANNEL_LIGHT_ELEVATION_DEG",
    "DEFAULT_LIGHTS",
    "LUT_SIZE",
    "LUT_SLOPE_RANGE",
    "Light",
    "background_image",
    "channel_lights",
    "linear_colour_response",
    "marker_stamp_table",
    "shading_lut",
]

#: Side of the slope -> colour-change table (odd, so slope 0 sits on a node).
LUT_SIZE = 129
#: Largest slope (mm/mm) the table covers on each axis; steeper slopes saturate.
LUT_SLOPE_RANGE = 2.0


@dataclass(frozen=True)
class Light:
    """One light of the ring: ``azimuth_deg`` of the direction towards it in image axes (x right,
    y down), its ``elevation_deg`` above the gel, and the colour it adds per unit n . l, ``rgb_dn``
    (DN)."""

    azimuth_deg: float
    elevation_deg: float
    rgb_dn: tuple[float, float, float]


#: The synthetic sensor's ring. Bottom: yellow-green; top-left: magenta-red; top-right:
#: cyan-blue, which gives the green/purple/cyan bands of a GelSight's contact rims.
DEFAULT_LIGHTS: tuple[Light, ...] = (
    Light(90.0, 30.0, (175.0, 240.0, 25.0)),
    Light(210.0, 30.0, (240.0, 60.0, 150.0)),
    Light(330.0, 30.0, (40.0, 175.0, 240.0)),
)
#: Elevation of the lights :func:`channel_lights` places (the default ring's): the first-order
#: response a real sensor's frames give does not fix it.
CHANNEL_LIGHT_ELEVATION_DEG = 30.0


def linear_colour_response(lights: tuple[Light, ...]) -> NDArray[np.float64]:
    """J (3, 2), DN per unit slope: the colour change per channel (rows R, G, B) for a small
    slope along x and y (columns), to first order (module docstring)."""
    out = np.zeros((3, 2), dtype=np.float64)
    for light in lights:
        az, el = math.radians(light.azimuth_deg), math.radians(light.elevation_deg)
        direction = -math.cos(el) * np.array([math.cos(az), math.sin(az)])
        out += np.asarray(light.rgb_dn, dtype=np.float64)[:, None] * direction[None, :]
    return out


def channel_lights(
    response_dn: NDArray[np.floating] | tuple[tuple[float, float], ...],
    elevation_deg: float = CHANNEL_LIGHT_ELEVATION_DEG,
) -> tuple[Light, Light, Light]:
    """One light per colour channel whose first-order response is ``response_dn`` (J, (3, 2) DN
    per unit slope, rows R, G, B): channel c's light lies opposite J_c, as bright as |J_c| /
    cos(elevation). A channel with J_c = 0 gets a dark light."""
    j = np.asarray(response_dn, dtype=np.float64)
    if j.shape != (3, 2) or not np.all(np.isfinite(j)):
        raise ValueError(f"a colour response is (3, 2) finite DN per unit slope, got shape {j.shape}")
    cos_el = math.cos(math.radians(elevation_deg))
    lights = []
    for c in range(3):
        jx, jy = float(j[c, 0]), float(j[c, 1])
        rgb = [0.0, 0.0, 0.0]
        rgb[c] = math.hypot(jx, jy) / cos_el
        azimuth = math.degrees(math.atan2(-jy, -jx)) if rgb[c] > 0.0 else 0.0
        lights.append(Light(azimuth, elevation_deg, (rgb[0], rgb[1], rgb[2])))
    return lights[0], lights[1], lights[2]


def shading_lut(
    light_gain: float, light_rotation_deg: float = 0.0, lights: tuple[Light, ...] = DEFAULT_LIGHTS
) -> NDArray[np.float32]:
    """Colour change (DN, float32, LUT_SIZE x LUT_SIZE x 3) against a flat gel, by surface slope.

    Index [j, i] holds slope_x = (i - c) / s, slope_y = (j - c) / s with c = (LUT_SIZE-1)/2 and
    s = c / LUT_SLOPE_RANGE, i.e. the layout cv2.remap expects with map_x from slope_x.
    ``lights`` is the ring (:data:`DEFAULT_LIGHTS`, or a real sensor's :func:`channel_lights`);
    ``light_gain`` scales all lights; ``light_rotation_deg`` turns the ring (a domain
    randomisation knob for mounting differences).
    """
    c = (LUT_SIZE - 1) / 2.0
    s = c / LUT_SLOPE_RANGE
    slope = (np.arange(LUT_SIZE, dtype=np.float64) - c) / s
    gx = slope[None, :]
    gy = slope[:, None]
    norm = np.sqrt(1.0 + gx * gx + gy * gy)
    nx, ny, nz = -gx / norm, -gy / norm, 1.0 / norm
    out = np.zeros((LUT_SIZE, LUT_SIZE, 3), dtype=np.float64)
    for light in lights:
        az = math.radians(light.azimuth_deg + light_rotation_deg)
        el = math.radians(light.elevation_deg)
        lx, ly, lz = math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)
        lit = np.maximum(nx * lx + ny * ly + nz * lz, 0.0)
        flat = max(lz, 0.0)
        out += (lit - flat)[..., None] * np.asarray(light.rgb_dn)[None, None, :]
    return (out * light_gain).astype(np.float32)


def background_image(
    height_px: int,
    width_px: int,
    base_rgb: tuple[float, float, float],
    gain: float,
    vignette_strength: float,
    edge_tints_rgb: tuple[tuple[float, float, float], ...],
    edge_tint_width_frac: float,
) -> NDArray[np.float32]:
    """No-contact gel image without markers or noise (float32 DN, H x W x 3).

    ``base_rgb`` times ``gain`` at the centre, darkened towards the corners by
    ``1 - vignette_strength * (r / r_corner)^2``, plus a colour tint along each side (left, top,
    right, bottom, in that order) that stays near full strength up to ``edge_tint_width_frac *
    min(H, W)`` from the side and fades beyond (logistic profile):
    the LEDs at the gel's edges light it unevenly, as the real frames show.
    """
    ys = (np.arange(height_px, dtype=np.float64) + 0.5) / height_px - 0.5
    xs = (np.arange(width_px, dtype=np.float64) + 0.5) / width_px - 0.5
    r2 = (xs[None, :] ** 2 + ys[:, None] ** 2) / 0.5
    vignette = 1.0 - vignette_strength * r2
    img = np.asarray(base_rgb, dtype=np.float64)[None, None, :] * (gain * vignette)[..., None]
    width = max(edge_tint_width_frac * min(height_px, width_px), 1e-6)
    softness = 0.3 * width
    col = np.arange(width_px, dtype=np.float64) + 0.5
    row = np.arange(height_px, dtype=np.float64) + 0.5
    distances = (
        np.broadcast_to(col[None, :], (height_px, width_px)),
        np.broadcast_to(row[:, None], (height_px, width_px)),
        np.broadcast_to((width_px - col)[None, :], (height_px, width_px)),
        np.broadcast_to((height_px - row)[:, None], (height_px, width_px)),
    )
    for tint, dist in zip(edge_tints_rgb, distances, strict=True):
        # a plateau near the side that falls off around ``width`` (logistic profile)
        profile = 1.0 / (1.0 + np.exp((dist - width) / softness))
        img += profile[..., None] * (gain * np.asarray(tint))[None, None, :]
    return np.clip(img, 0.0, 255.0).astype(np.float32)


def marker_stamp_table(
    radius_mm: float, mm_per_px: float, phases: int
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """Pre-drawn marker dots at ``phases`` x ``phases`` sub-pixel positions.

    Returns (table, offsets): table[py, px] is an S x S float32 weight patch (1 at the dark core,
    falling smoothly to 0 as exp(-(rho / r_m)^4), the look of a slightly defocused printed dot) for
    a marker whose centre lies ``(px / phases, py / phases)`` pixels right of / below an integer
    pixel; offsets (S,) are the pixel offsets of the patch columns/rows from that integer pixel.
    """
    radius_px = radius_mm / mm_per_px
    half = math.ceil(1.45 * radius_px)
    offsets = np.arange(-half, half + 1, dtype=np.int64)
    frac = np.arange(phases, dtype=np.float64) / phases
    dx = offsets[None, :] - frac[:, None]  # (phases, S)
    d2x = dx[None, :, None, :] ** 2  # (1, px, 1, S)
    d2y = dx[:, None, :, None] ** 2  # (py, 1, S, 1)
    rho2 = (d2x + d2y) / (radius_px * radius_px)
    table = np.exp(-(rho2 * rho2)).astype(np.float32)
    table[table < 0.02] = 0.0  # below 1.5 DN at full darkness: lost in the noise
    return table, offsets
