"""Procedurally generated training objects: seeded random shapes, stiffnesses and surfaces.

The paper collects its training data on four blocks, all flat-faced (Sec. III-D). In our
simulator a model trained on those four alone has never seen a curved or textured imprint, or an
object far softer than the gel, and reads the imprint of a bagel as no contact at all
(``docs/experiments.md``). Domain randomisation over object geometry and material is the usual
remedy: these objects span the range of graspable household objects in general (not any
catalogue object in particular) and are drawn from fixed ranges, set once, independently of the
evaluation objects.

Draws per object (uniform unless marked log-uniform; ``ProceduralRanges`` holds the numbers):

    kind         sphere, ellipsoid, cylinder, box, flat   (equal odds)
    R            curvature radius (sphere, cylinder, ellipsoid major)       mm   log-uniform
    R2 / R       ellipsoid minor-to-major radius ratio                       -
    W0           width across the grasp (2 R for round shapes, capped)       mm
    a x b        face footprint of boxes and flats                           mm
    E            Young's modulus                                             MPa  log-uniform
    nu           Poisson ratio                                               -
    mu_g, mu_d   friction with the gel; mu_d = mu_g x (dummy ratio)          -
    A_t, L_t     texture amplitude (0 with probability ``smooth_fraction``)  mm
                 and wavelength                                              mm
    theta        in-plane axis of cylinders, boxes and ellipsoids            deg
    r_f, tau     stress-relaxation fraction and time                         -, s

Objects have no damage limit (collection must not break them) and no loose contents; their
``sources`` say they are procedural. Names are ``<prefix>_<index>`` (``proc_000`` ...).
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, fields, replace
from typing import Any

import numpy as np

from letac.config import require
from letac.physics.objects import ObjectSpec
from letac.types import SurfaceKind, SurfaceSpec

__all__ = ["ProceduralRanges", "objects_to_mapping", "procedural_objects"]

Range = tuple[float, float]

_KINDS: tuple[SurfaceKind, ...] = (
    SurfaceKind.SPHERE,
    SurfaceKind.ELLIPSOID,
    SurfaceKind.CYLINDER,
    SurfaceKind.BOX,
    SurfaceKind.FLAT,
)


#: The ObjectSpec fields each procedural object draws (its ``sources`` name them).
_DRAWN_FIELDS: tuple[str, ...] = (
    "width_mm",
    "surface",
    "mass_kg",
    "elastic_modulus_mpa",
    "poisson_ratio",
    "compressible_fraction",
    "mu_gel",
    "mu_dummy",
    "relaxation_fraction",
    "relaxation_time_s",
)


def _check(name: str, r: Range, lo: float, hi: float = math.inf) -> None:
    require(
        len(r) == 2 and math.isfinite(r[0]) and math.isfinite(r[1]) and lo <= r[0] <= r[1] <= hi,
        f"{name} must be (low, high) with {lo} <= low <= high <= {hi}, got {r}",
    )


@dataclass(frozen=True)
class ProceduralRanges:
    """Ranges the procedural objects are drawn from (module docstring; units in the names).

    Defaults: household objects in general - radii of a grape to a melon's flank, widths that fit
    the WSG 50 with room to close, moduli from bread crumb and foam (~0.02 MPa) to hard plastic
    (~3 GPa), silicone friction 0.4-1.0 (DESIGN.md quotes 0.25-1.0 for silicone on common
    materials).
    """

    radius_mm: Range = (6.0, 60.0)
    ellipsoid_ratio: Range = (0.4, 1.0)
    round_width_max_mm: float = 60.0
    flat_width_mm: Range = (4.0, 50.0)
    face_size_mm: Range = (8.0, 40.0)
    fillet_mm: Range = (0.5, 4.0)
    elastic_modulus_mpa: Range = (0.02, 3000.0)
    poisson_ratio: Range = (0.3, 0.49)
    compressible_fraction: Range = (0.3, 0.7)
    mu_gel: Range = (0.4, 1.0)
    dummy_ratio: Range = (0.6, 0.95)
    smooth_fraction: float = 0.4
    texture_amplitude_mm: Range = (0.02, 0.2)
    texture_wavelength_mm: Range = (0.8, 4.0)
    relaxation_fraction: Range = (0.0, 0.2)
    relaxation_time_s: Range = (0.5, 2.0)
    mass_kg: Range = (0.01, 0.3)

    def __post_init__(self) -> None:
        _check("radius_mm", self.radius_mm, 1e-3)
        _check("ellipsoid_ratio", self.ellipsoid_ratio, 1e-3, 1.0)
        require(
            math.isfinite(self.round_width_max_mm) and 0.0 < self.round_width_max_mm <= 110.0,
            f"round_width_max_mm must be in (0, 110], got {self.round_width_max_mm}",
        )
        _check("flat_width_mm", self.flat_width_mm, 1e-3, 110.0)
        _check("face_size_mm", self.face_size_mm, 1e-3)
        _check("fillet_mm", self.fillet_mm, 0.0)
        _check("elastic_modulus_mpa", self.elastic_modulus_mpa, 1e-6)
        _check("poisson_ratio", self.poisson_ratio, 0.0, 0.4999)
        _check("compressible_fraction", self.compressible_fraction, 1e-3, 1.0)
        _check("mu_gel", self.mu_gel, 1e-3, 3.0)
        _check("dummy_ratio", self.dummy_ratio, 1e-3, 1.0)
        require(
            0.0 <= self.smooth_fraction <= 1.0,
            f"smooth_fraction must be in [0, 1], got {self.smooth_fraction}",
        )
        _check("texture_amplitude_mm", self.texture_amplitude_mm, 0.0)
        _check("texture_wavelength_mm", self.texture_wavelength_mm, 1e-3)
        _check("relaxation_fraction", self.relaxation_fraction, 0.0, 0.99)
        _check("relaxation_time_s", self.relaxation_time_s, 1e-3)
        _check("mass_kg", self.mass_kg, 1e-6)


def _log_uniform(rng: np.random.Generator, r: Range) -> float:
    return float(math.exp(rng.uniform(math.log(r[0]), math.log(r[1]))))


def _uniform(rng: np.random.Generator, r: Range) -> float:
    return float(rng.uniform(r[0], r[1]))


def _surface(
    rng: np.random.Generator, ranges: ProceduralRanges, texture_seed: int
) -> tuple[SurfaceSpec, float]:
    """(surface, width across the grasp in mm) of one object."""
    kind = _KINDS[int(rng.integers(len(_KINDS)))]
    axis = _uniform(rng, (0.0, 180.0))
    smooth = bool(rng.uniform() < ranges.smooth_fraction)
    amplitude = 0.0 if smooth else _uniform(rng, ranges.texture_amplitude_mm)
    wavelength = _uniform(rng, ranges.texture_wavelength_mm)
    smooth_surface, width_mm = _shape(rng, ranges, kind, axis)
    textured = replace(
        smooth_surface,
        texture_amplitude_mm=round(amplitude, 4),
        texture_wavelength_mm=round(wavelength, 3),
        texture_seed=texture_seed,
    )
    return textured, width_mm


def _shape(
    rng: np.random.Generator, ranges: ProceduralRanges, kind: SurfaceKind, axis: float
) -> tuple[SurfaceSpec, float]:
    """(smooth surface of ``kind``, width across the grasp in mm)."""
    if kind in (SurfaceKind.SPHERE, SurfaceKind.ELLIPSOID, SurfaceKind.CYLINDER):
        radius = _log_uniform(rng, ranges.radius_mm)
        width = min(2.0 * radius, ranges.round_width_max_mm)
        if kind is SurfaceKind.ELLIPSOID:
            radius2 = radius * _uniform(rng, ranges.ellipsoid_ratio)
            surface = SurfaceSpec(
                kind,
                radius_mm=round(radius, 2),
                radius2_mm=round(radius2, 2),
                axis_deg=round(axis, 1),
            )
        elif kind is SurfaceKind.CYLINDER:
            length = max(_uniform(rng, ranges.face_size_mm), 2.0 * radius)
            size = (round(length, 2), round(2.0 * radius, 2))
            surface = SurfaceSpec(kind, radius_mm=round(radius, 2), size_mm=size, axis_deg=round(axis, 1))
        else:
            surface = SurfaceSpec(kind, radius_mm=round(radius, 2), radius2_mm=round(radius, 2))
        return surface, round(width, 2)
    width = _uniform(rng, ranges.flat_width_mm)
    size = (round(_uniform(rng, ranges.face_size_mm), 2), round(_uniform(rng, ranges.face_size_mm), 2))
    fillet = min(_uniform(rng, ranges.fillet_mm), 0.25 * min(size))
    box_axis = round(axis, 1) if kind is SurfaceKind.BOX else 0.0
    surface = SurfaceSpec(kind, size_mm=size, fillet_mm=round(fillet, 2), axis_deg=box_axis)
    return surface, round(width, 2)


def procedural_objects(
    count: int, seed: int = 0, ranges: ProceduralRanges | None = None, prefix: str = "proc"
) -> dict[str, ObjectSpec]:
    """``count`` seeded random objects (same seed, same objects), named ``<prefix>_000`` on."""
    require(count >= 1, f"count must be >= 1, got {count}")
    require(bool(prefix) and prefix.isidentifier(), f"prefix must be a word, got {prefix!r}")
    r = ranges if ranges is not None else ProceduralRanges()
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5EED0B]))
    out: dict[str, ObjectSpec] = {}
    digits = max(3, len(str(count - 1)))
    for i in range(count):
        name = f"{prefix}_{i:0{digits}d}"
        surface, width = _surface(rng, r, texture_seed=1000 + i)
        mu_gel = _uniform(rng, r.mu_gel)
        modulus = _log_uniform(rng, r.elastic_modulus_mpa)
        out[name] = ObjectSpec(
            name=name,
            description=f"procedural training object {i} ({surface.kind.value}, seed {seed})",
            width_mm=width,
            surface=surface,
            mass_kg=round(_log_uniform(rng, r.mass_kg), 4),
            elastic_modulus_mpa=float(f"{modulus:.4g}"),
            poisson_ratio=round(_uniform(rng, r.poisson_ratio), 3),
            compressible_fraction=round(_uniform(rng, r.compressible_fraction), 3),
            mu_gel=round(mu_gel, 3),
            mu_dummy=round(mu_gel * _uniform(rng, r.dummy_ratio), 3),
            relaxation_fraction=round(_uniform(rng, r.relaxation_fraction), 3),
            relaxation_time_s=round(_uniform(rng, r.relaxation_time_s), 3),
            sources=dict.fromkeys(
                _DRAWN_FIELDS, f"procedural: procedural_objects(count={count}, seed={seed})"
            ),
        )
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, SurfaceKind):
        return value.value
    return value


def objects_to_mapping(objects: dict[str, ObjectSpec]) -> dict[str, Any]:
    """The ``--objects FILE`` TOML schema for ``objects`` (fields at their default are left out),
    so :func:`letac.physics.objects.objects_from_mapping` reads back the same objects."""
    defaults = {f.name: f.default for f in fields(ObjectSpec) if f.default is not MISSING}
    surface_defaults = {f.name: f.default for f in fields(SurfaceSpec)}
    tables: dict[str, Any] = {}
    for name, obj in objects.items():
        table: dict[str, Any] = {}
        for f in fields(ObjectSpec):
            value = getattr(obj, f.name)
            if f.name == "name":
                continue
            if f.name == "surface":
                table["surface"] = {
                    sf.name: _plain(getattr(value, sf.name))
                    for sf in fields(SurfaceSpec)
                    if sf.name == "kind" or getattr(value, sf.name) != surface_defaults[sf.name]
                }
                continue
            if f.name == "sources":
                if value:
                    table["sources"] = dict(value)
                continue
            if f.name == "geometry":
                if value is not None:  # absolute paths (objects_from_mapping resolved them)
                    table["geometry"] = {
                        g.name: getattr(value, g.name)
                        for g in fields(value)
                        if getattr(value, g.name) != g.default
                    }
                continue
            if f.name in defaults and value == defaults[f.name]:
                continue
            if value is None:
                continue
            table[f.name] = _plain(value)
        tables[name] = table
    return {"schema_version": 1, "objects": tables}
