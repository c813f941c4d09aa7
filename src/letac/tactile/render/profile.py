"""A sensor profile: the appearance of one real GelSight, fitted from its recorded frames.

The profile is what ``letac sensor calibrate`` writes and what ``--sensor-profile`` reads. It
holds the figures the simulated sensor takes from the real one rather than from a synthetic
model (an example-based simulator, as Taxim calibrates its optics on real presses):

* the frame size and pixel pitch;
* a **background bank**: real no-contact frames, grouped by recording (a group's frames are
  consecutive frames of one static scene, so a simulated trial that cycles through one group
  carries the real sensor's temporal noise, vignetting, LED tints, marker lattice, dot shape and
  JPEG artefacts, all of it measured rather than modelled);
* the gains that scale the physics-driven contact signal (shading per colour channel, marker
  field) and the darkening of the pressed coating, fitted on contact frames of known materials;
* the pressed coating's colour change (``press_darkening_dn_per_mm``): where the gel is pressed
  in, its coating changes colour in proportion to how far, on top of the slope shading;
* the colour response to slope (``colour_response_dn``, J: how much each channel changes per
  unit surface slope along x and y), measured inside a flat block's imprint on a domed pad,
  which the synthetic shading then uses in place of its own light ring;
* the JPEG quality of the recordings (re-applied to simulated frames);
* the measured figures the fit used, for the record (``measured``).

Files: ``NAME.toml`` (everything but the bank) and ``NAME.bank.npz`` beside it (the bank's
frames as their original JPEG bytes, so the real pixels are kept exactly).

Symbol table (symbol -> code name -> unit):

============  ===========================  ==============================================
symbol        code name                    unit
============  ===========================  ==============================================
g_s           ``shading_gain``             -, per RGB channel, on the synthetic shading
J             ``colour_response_dn``       DN per unit slope, (3, 2): the sensor's colour response
g_m           ``marker_gain``              -, on the synthetic marker field
k_d           ``darkening_dn``             DN at full cover, per RGB channel
g_d           ``darkening_gap_mm``         mm, gap to the gel within which the object covers a pixel
k_p           ``press_darkening_dn_per_mm`` DN per mm of the gel's dent, per RGB channel
A_sat         ``darkening_cover_fraction`` -, covered fraction of the view for full darkening
q             ``jpeg_quality``             1-100 (0: no re-compression)
============  ===========================  ==============================================
"""

from __future__ import annotations

import functools
import io
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import (
    atomic_write_bytes,
    atomic_write_text,
    dump_toml,
    from_mapping,
    load_toml,
    require,
    to_mapping,
)
from letac.errors import ConfigError, DataError
from letac.physics.contact import GEL_LAYERS, GelSpec
from letac.types import NEAR_GAP_MAX_MM

__all__ = [
    "MAX_PRESS_DARKENING_DN_PER_MM",
    "BackgroundBank",
    "SensorProfile",
    "default_profile_path",
    "load_profile",
    "save_profile",
    "shared_profile",
]

_RGB = tuple[float, float, float]
_XY = tuple[float, float]
#: Gap (mm) to the gel within which an object darkens the view (an estimate: the authors' frames
#: darken uniformly also at the view's edge, where their 45 mm dome keeps a block's face 0.6 mm
#: off the gel, so the reach is at least that; 1 mm is as far as we can tell it is not more).
DARKENING_GAP_MM = 1.0
#: Largest |k_p| accepted, DN per mm of dent (0.2 mm of dent then changes a channel by 200 DN).
MAX_PRESS_DARKENING_DN_PER_MM = 1000.0
#: The shipped default: the LeTac-MPC authors' GelSight, fitted on ``letac-real-dev``.
DEFAULT_PROFILE_NAME = "letac-real-dev"


@dataclass(frozen=True)
class SensorProfile:
    """What the simulated sensor takes from a real one (see the module docstring).

    ``render_overrides`` are :class:`~letac.tactile.render.config.RenderConfig` fields for the
    physics-driven part (gel mechanics as the optics see it); geometry, markers and noise come
    from the bank and are not overridable there. ``gel_dome_radius_mm`` (None: a flat pad) is the
    curvature radius of the sensor's domed gel, a physical property of the pad that the contact
    mechanics and the renderer both use (:attr:`gel`), as are ``gel_layer``, how its thin layer
    bears a curved contact (``letac.physics.contact.GEL_LAYERS``), and ``gel_thickness_mm`` (None:
    :class:`~letac.physics.contact.GelSpec`'s typical 2.5 mm). ``colour_response_dn`` (None: the
    synthetic light ring) is J, rows R, G, B, columns x, y, DN per unit slope (the renderer
    checks its range: :class:`~letac.tactile.render.config.RenderConfig`).
    """

    name: str
    source: str
    height_px: int
    width_px: int
    mm_per_px: float
    mm_per_px_y: float
    shading_gain: _RGB = (1.0, 1.0, 1.0)
    colour_response_dn: tuple[_XY, _XY, _XY] | None = None
    marker_gain: float = 1.0
    darkening_dn: _RGB = (0.0, 0.0, 0.0)
    darkening_gap_mm: float = DARKENING_GAP_MM
    darkening_cover_fraction: float = 0.5
    press_darkening_dn_per_mm: _RGB = (0.0, 0.0, 0.0)
    jpeg_quality: int = 0
    gel_dome_radius_mm: float | None = None
    gel_layer: str = "winkler"
    gel_thickness_mm: float | None = None
    render_overrides: dict[str, float] = field(default_factory=dict)
    measured: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check ranges; a bad value raises ConfigError naming the field."""
        require(bool(self.name.strip()), "SensorProfile.name must not be empty")
        require(
            16 <= self.height_px <= 4096,
            f"SensorProfile.height_px must be in [16, 4096], got {self.height_px}",
        )
        require(
            16 <= self.width_px <= 4096, f"SensorProfile.width_px must be in [16, 4096], got {self.width_px}"
        )
        for name in ("mm_per_px", "mm_per_px_y"):
            value = getattr(self, name)
            require(0.005 <= value <= 1.0, f"SensorProfile.{name} must be in [0.005, 1] mm, got {value}")
        require(
            len(self.shading_gain) == 3 and all(0.0 <= g <= 10.0 for g in self.shading_gain),
            f"SensorProfile.shading_gain must be three values in [0, 10], got {self.shading_gain}",
        )
        require(
            0.0 <= self.marker_gain <= 10.0,
            f"SensorProfile.marker_gain must be in [0, 10], got {self.marker_gain}",
        )
        require(
            len(self.darkening_dn) == 3 and all(abs(d) <= 255.0 for d in self.darkening_dn),
            f"SensorProfile.darkening_dn must be three values within +-255 DN, got {self.darkening_dn}",
        )
        require(
            len(self.press_darkening_dn_per_mm) == 3
            and all(
                math.isfinite(k) and abs(k) <= MAX_PRESS_DARKENING_DN_PER_MM
                for k in self.press_darkening_dn_per_mm
            ),
            "SensorProfile.press_darkening_dn_per_mm must be three values within "
            f"+-{MAX_PRESS_DARKENING_DN_PER_MM:g} DN/mm, got {self.press_darkening_dn_per_mm}",
        )
        require(
            0.0 <= self.darkening_gap_mm <= NEAR_GAP_MAX_MM,
            f"SensorProfile.darkening_gap_mm must be in [0, {NEAR_GAP_MAX_MM:g}] mm, "
            f"got {self.darkening_gap_mm}",
        )
        require(
            0.01 <= self.darkening_cover_fraction <= 1.0,
            "SensorProfile.darkening_cover_fraction must be in [0.01, 1], "
            f"got {self.darkening_cover_fraction}",
        )
        require(
            0 <= self.jpeg_quality <= 100,
            f"SensorProfile.jpeg_quality must be in [0, 100] (0: none), got {self.jpeg_quality}",
        )
        require(
            self.gel_layer in GEL_LAYERS,
            f"SensorProfile.gel_layer must be one of {', '.join(GEL_LAYERS)}, got {self.gel_layer!r}",
        )
        if self.gel_thickness_mm is not None:
            require(
                0.2 <= self.gel_thickness_mm <= 20.0,
                f"SensorProfile.gel_thickness_mm must be in [0.2, 20] mm (omit it for the typical "
                f"{GelSpec.thickness_mm:g} mm), got {self.gel_thickness_mm}",
            )
        if self.gel_dome_radius_mm is not None:
            require(
                1.0 <= self.gel_dome_radius_mm <= 10_000.0,
                f"SensorProfile.gel_dome_radius_mm must be in [1, 10000] mm (omit it for a flat pad), "
                f"got {self.gel_dome_radius_mm}",
            )

    @property
    def gel(self) -> GelSpec:
        """The sensor's gel pad for the contact mechanics: the default XP-565 layer, domed as
        this profile measured (flat without a dome radius), bearing contacts as its
        ``gel_layer`` says, as thick as measured."""
        dome = math.inf if self.gel_dome_radius_mm is None else self.gel_dome_radius_mm
        thickness = GelSpec.thickness_mm if self.gel_thickness_mm is None else self.gel_thickness_mm
        return GelSpec(dome_radius_mm=dome, layer=self.gel_layer, thickness_mm=thickness)


@dataclass(frozen=True)
class BackgroundBank:
    """Real no-contact frames, ``frames`` (N, H, W, 3) uint8 RGB, and the recording each came
    from, ``group`` (N,) int: frames of one group are consecutive frames of one static scene."""

    frames: NDArray[np.uint8]
    group: NDArray[np.int64]
    jpeg: tuple[bytes, ...] = ()

    def __post_init__(self) -> None:
        """Check shapes."""
        if self.frames.ndim != 4 or self.frames.shape[-1] != 3 or self.frames.dtype != np.uint8:
            raise ConfigError(f"background bank frames must be (N, H, W, 3) uint8, got {self.frames.shape}")
        if self.group.shape != (self.frames.shape[0],):
            raise ConfigError("background bank: one group id per frame is needed")
        if self.frames.shape[0] == 0:
            raise ConfigError("background bank is empty; calibrate with no-contact frames")

    @property
    def groups(self) -> list[NDArray[np.int64]]:
        """Indices of the frames of each group, in recording order."""
        return [np.flatnonzero(self.group == g) for g in np.unique(self.group)]

    @classmethod
    def from_jpeg(cls, jpeg: list[bytes], group: list[int]) -> BackgroundBank:
        """Decode a bank stored as JPEG bytes (RGB frames)."""
        frames = []
        for i, data in enumerate(jpeg):
            bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
            if bgr is None:
                raise DataError(f"background bank frame {i} is not a readable JPEG; recalibrate the profile")
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        if len({f.shape for f in frames}) > 1:
            raise DataError("background bank frames differ in size; recalibrate the profile")
        return cls(frames=np.stack(frames), group=np.asarray(group, dtype=np.int64), jpeg=tuple(jpeg))


def bank_path(profile_path: str | Path) -> Path:
    """The bank file beside a profile TOML: ``NAME.bank.npz``."""
    path = Path(profile_path)
    return path.with_name(path.stem + ".bank.npz")


def default_profile_path() -> Path:
    """The shipped default profile (the authors' sensor, fitted on ``letac-real-dev``)."""
    return Path(str(resources.files("letac") / "assets" / "sensors" / f"{DEFAULT_PROFILE_NAME}.toml"))


def load_profile(path: str | Path | None = None) -> tuple[SensorProfile, BackgroundBank]:
    """Read a profile and its bank (``None``: the shipped default); one-line errors name the
    file and the fix."""
    p = default_profile_path() if path is None else Path(path)
    if not p.is_file():
        raise ConfigError(f"sensor profile {p} not found; make one with `letac sensor calibrate`")
    data = load_toml(p)
    if "darkening_depth_mm" in data:
        raise ConfigError(
            f"{p}: darkening_depth_mm was replaced by darkening_gap_mm (the darkening follows how "
            "close the object is, not how deep it presses); refit the profile with `letac sensor "
            f"calibrate`, or replace the key by darkening_gap_mm = {DARKENING_GAP_MM}"
        )
    profile = from_mapping(SensorProfile, data, where=str(p))
    bp = bank_path(p)
    if not bp.is_file():
        raise ConfigError(f"sensor profile {p} has no background bank {bp.name} beside it; recalibrate")
    try:
        with np.load(bp, allow_pickle=False) as z:
            blob = np.asarray(z["jpeg_blob"], dtype=np.uint8)
            offsets = np.asarray(z["offsets"], dtype=np.int64)
            group = np.asarray(z["group"], dtype=np.int64)
    except (OSError, KeyError, ValueError) as exc:
        raise DataError(f"background bank {bp} is unreadable ({exc}); recalibrate the profile") from None
    jpeg = [blob[offsets[i] : offsets[i + 1]].tobytes() for i in range(len(offsets) - 1)]
    bank = BackgroundBank.from_jpeg(jpeg, [int(g) for g in group])
    if bank.frames.shape[1:3] != (profile.height_px, profile.width_px):
        raise DataError(
            f"background bank {bp.name} holds {bank.frames.shape[2]}x{bank.frames.shape[1]} frames but the "
            f"profile says {profile.width_px}x{profile.height_px}; recalibrate"
        )
    return profile, bank


@functools.lru_cache(maxsize=8)
def shared_profile(name: str) -> tuple[SensorProfile, BackgroundBank]:
    """The profile named on a command line or in a config (a TOML path, or "default" for the
    shipped one), read once per process and shared read-only by every sensor built on it."""
    return load_profile(None if name == "default" else name)


def save_profile(path: str | Path, profile: SensorProfile, bank: BackgroundBank) -> None:
    """Write ``NAME.toml`` and ``NAME.bank.npz`` atomically (the bank as its JPEG bytes)."""
    if len(bank.jpeg) != bank.frames.shape[0]:
        raise ConfigError("a bank to save must keep its frames' JPEG bytes (BackgroundBank.from_jpeg)")
    p = Path(path)
    offsets = np.cumsum([0] + [len(b) for b in bank.jpeg]).astype(np.int64)
    blob = np.frombuffer(b"".join(bank.jpeg), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, jpeg_blob=blob, offsets=offsets, group=bank.group)
    atomic_write_bytes(bank_path(p), buf.getvalue())
    header = (
        f"# Sensor profile {profile.name}: fitted by `letac sensor calibrate` on {profile.source}.\n"
        f"# The background bank (real no-contact frames) is {bank_path(p).name} beside this file.\n"
    )
    mapping: dict[str, Any] = to_mapping(profile)
    atomic_write_text(p, header + dump_toml(mapping))
