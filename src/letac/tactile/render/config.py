"""The simulated GelSight's configuration: :class:`RenderConfig` (frame geometry, markers,
lighting, noise, the gel mechanics as the optics see it), validated on construction."""

from __future__ import annotations

import math
from dataclasses import dataclass

from letac.config import require

__all__ = ["MAX_COLOUR_RESPONSE_DN", "RenderConfig"]

_RGB = tuple[float, float, float]
_XY = tuple[float, float]
#: Largest |J| entry accepted, DN per unit slope (a slope of 0.1 then changes a channel by 200 DN).
MAX_COLOUR_RESPONSE_DN = 2000.0


def _finite(value: float) -> bool:
    return math.isfinite(value)


@dataclass(frozen=True)
class RenderConfig:
    """Everything the simulated GelSight image depends on (all fields can be domain-randomised).

    Geometry: ``height_px`` x ``width_px`` output image at ``mm_per_px`` per pixel along x and
    ``mm_per_px_y`` along y (``None``: square pixels). The default is a GelSight Mini after its
    15 % crop: 240 x 320 at 0.063 mm/px. :meth:`letac_dataset_224` gives the authors' 224 x 224
    portrait frames (the same gel area squeezed to a square).

    Markers: a square grid of pitch ``marker_pitch_mm`` centred on the pad (shifted by
    ``marker_offset_px``, each dot displaced by a fabrication jitter of RMS ``marker_jitter_mm``
    drawn from ``marker_seed``), dots of radius ``marker_radius_mm`` blended towards
    ``marker_rgb`` by ``marker_darkness`` at their core.

    Lighting: ``background_rgb`` times ``background_gain`` at the pad centre, vignetting,
    coloured tints along the sides (``edge_tints_rgb``: left, top, right, bottom), a fixed blotchy
    gel pattern of RMS ``background_texture_dn`` (drawn from ``noise_seed``), shading
    contrast ``light_gain``; ``light_rotation_deg`` turns the light ring. ``colour_response_dn``
    (None: the synthetic ring, ``optics.DEFAULT_LIGHTS``) is a real sensor's first-order colour
    response to slope, J (rows R, G, B; columns x, y; DN per unit slope), which the optics
    realise with one light per channel (``optics.channel_lights``).

    Noise: Gaussian, ``noise_std`` DN, ``noise_bank_size`` frames pre-drawn from ``noise_seed``,
    added last (over the markers too). The bank's frames are windows of one long draw at shuffled
    offsets: each pixel sees independent values from frame to frame and each frame is white, but
    the bank takes under two frames of memory instead of N, so adding it stays in cache.

    Gel mechanics as seen by the optics: ``skirt_sigma_mm`` (+ ``skirt_conformity_gain`` times
    conformity, relative), ``pileup_gain`` and ``pileup_sigma_ratio`` (the ridge of displaced gel
    around a dent, as a fraction of the wide blur of the indentation beyond the skirt, and that
    blur's width over the skirt's), ``shear_decay_mm``, ``slip_rim_fraction``, ``bulge_gain_mm``,
    ``bulge_sigma_mm``. ``optics_downsample`` is the coarsening of the shading grid (1, 2 or 3;
    2 at the defaults, about 0.13 mm; 3 is about 15 % faster and looks the same, but shifts the
    contact-area features the closed-loop controller tests were tuned on).
    """

    height_px: int = 240
    width_px: int = 320
    mm_per_px: float = 0.063
    mm_per_px_y: float | None = None
    marker_pitch_mm: float = 1.42
    marker_radius_mm: float = 0.19
    marker_darkness: float = 0.78
    marker_rgb: _RGB = (34.0, 38.0, 8.0)
    marker_offset_px: tuple[float, float] = (0.0, 0.0)
    marker_jitter_mm: float = 0.02
    marker_seed: int = 0
    background_rgb: _RGB = (156.0, 164.0, 94.0)
    background_gain: float = 1.0
    vignette_strength: float = 0.15
    edge_tints_rgb: tuple[_RGB, _RGB, _RGB, _RGB] = (
        (0.0, -12.0, -90.0),
        (-30.0, -48.0, -18.0),
        (8.0, -18.0, -7.0),
        (-33.0, -25.0, -52.0),
    )
    edge_tint_width_frac: float = 0.08
    background_texture_dn: float = 2.5
    light_gain: float = 1.0
    light_rotation_deg: float = 0.0
    colour_response_dn: tuple[_XY, _XY, _XY] | None = None
    noise_std: float = 2.0
    noise_bank_size: int = 16
    noise_seed: int = 0
    skirt_sigma_mm: float = 0.22
    skirt_conformity_gain: float = 2.5
    pileup_gain: float = 1.0
    pileup_sigma_ratio: float = 2.5
    shear_decay_mm: float = 1.6
    slip_rim_fraction: float = 0.35
    bulge_gain_mm: float = 0.7
    bulge_sigma_mm: float = 0.9
    optics_downsample: int = 2

    def __post_init__(self) -> None:
        """Check ranges; a bad value raises ConfigError naming the field."""
        require(
            16 <= self.height_px <= 4096,
            f"RenderConfig.height_px must be in [16, 4096], got {self.height_px}",
        )
        require(
            16 <= self.width_px <= 4096, f"RenderConfig.width_px must be in [16, 4096], got {self.width_px}"
        )
        require(
            _finite(self.mm_per_px) and 0.005 <= self.mm_per_px <= 1.0,
            f"RenderConfig.mm_per_px must be in [0.005, 1] mm, got {self.mm_per_px}",
        )
        if self.mm_per_px_y is not None:
            require(
                _finite(self.mm_per_px_y) and 0.005 <= self.mm_per_px_y <= 1.0,
                f"RenderConfig.mm_per_px_y must be in [0.005, 1] mm or None, got {self.mm_per_px_y}",
            )
        require(
            _finite(self.marker_pitch_mm) and self.marker_pitch_mm > 4.0 * self.marker_radius_mm,
            f"RenderConfig.marker_pitch_mm must exceed 4 x marker_radius_mm, got {self.marker_pitch_mm}",
        )
        require(
            _finite(self.marker_radius_mm) and self.marker_radius_mm >= 0.0,
            f"RenderConfig.marker_radius_mm must be >= 0, got {self.marker_radius_mm}",
        )
        require(
            0.0 <= self.marker_darkness <= 1.0,
            f"RenderConfig.marker_darkness must be in [0, 1], got {self.marker_darkness}",
        )
        for name in ("marker_rgb", "background_rgb"):
            rgb = getattr(self, name)
            require(
                len(rgb) == 3 and all(_finite(v) and 0.0 <= v <= 255.0 for v in rgb),
                f"RenderConfig.{name} must be three values in [0, 255], got {rgb}",
            )
        require(
            len(self.edge_tints_rgb) == 4
            and all(
                len(t) == 3 and all(_finite(v) and abs(v) <= 255.0 for v in t) for t in self.edge_tints_rgb
            ),
            "RenderConfig.edge_tints_rgb must be four RGB triples (left, top, right, bottom) within +-255",
        )
        require(
            len(self.marker_offset_px) == 2
            and all(_finite(v) and abs(v) <= 64.0 for v in self.marker_offset_px),
            f"RenderConfig.marker_offset_px must be two values within +-64 px, got {self.marker_offset_px}",
        )
        checks: tuple[tuple[str, float, float, float], ...] = (
            ("marker_jitter_mm", self.marker_jitter_mm, 0.0, 0.5),
            ("background_gain", self.background_gain, 0.0, 4.0),
            ("vignette_strength", self.vignette_strength, 0.0, 1.0),
            ("edge_tint_width_frac", self.edge_tint_width_frac, 0.001, 1.0),
            ("background_texture_dn", self.background_texture_dn, 0.0, 50.0),
            ("light_gain", self.light_gain, 0.0, 10.0),
            ("light_rotation_deg", self.light_rotation_deg, -360.0, 360.0),
            ("noise_std", self.noise_std, 0.0, 50.0),
            ("skirt_sigma_mm", self.skirt_sigma_mm, 0.0, 5.0),
            ("skirt_conformity_gain", self.skirt_conformity_gain, 0.0, 20.0),
            ("pileup_gain", self.pileup_gain, 0.0, 5.0),
            ("pileup_sigma_ratio", self.pileup_sigma_ratio, 1.0, 10.0),
            ("shear_decay_mm", self.shear_decay_mm, 0.01, 20.0),
            ("slip_rim_fraction", self.slip_rim_fraction, 0.0, 1.0),
            ("bulge_gain_mm", self.bulge_gain_mm, 0.0, 10.0),
            ("bulge_sigma_mm", self.bulge_sigma_mm, 0.05, 10.0),
        )
        for name, value, lo, hi in checks:
            require(
                _finite(value) and lo <= value <= hi,
                f"RenderConfig.{name} must be in [{lo}, {hi}], got {value}",
            )
        if self.colour_response_dn is not None:
            rows = self.colour_response_dn
            require(
                len(rows) == 3
                and all(
                    len(r) == 2 and all(_finite(v) and abs(v) <= MAX_COLOUR_RESPONSE_DN for v in r)
                    for r in rows
                ),
                "RenderConfig.colour_response_dn must be three (x, y) pairs (R, G, B) within "
                f"+-{MAX_COLOUR_RESPONSE_DN:g} DN per unit slope, got {rows}",
            )
        require(
            1 <= self.noise_bank_size <= 256,
            f"RenderConfig.noise_bank_size must be in [1, 256], got {self.noise_bank_size}",
        )
        require(
            self.optics_downsample in (1, 2, 3),
            f"RenderConfig.optics_downsample must be 1, 2 or 3, got {self.optics_downsample}",
        )

    @property
    def pitch_y_mm(self) -> float:
        """Output pixel pitch along y in mm."""
        return self.mm_per_px if self.mm_per_px_y is None else self.mm_per_px_y

    @property
    def field_mm(self) -> tuple[float, float]:
        """Imaged gel area (height, width) in mm."""
        return self.height_px * self.pitch_y_mm, self.width_px * self.mm_per_px

    @classmethod
    def letac_dataset_224(cls) -> RenderConfig:
        """The LeTac-MPC authors' frames: a 240 x 320 (portrait) Mini view resized to 224 x 224."""
        return cls(height_px=224, width_px=224, mm_per_px=240 * 0.063 / 224, mm_per_px_y=320 * 0.063 / 224)
