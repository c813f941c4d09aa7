"""Grasped-object models: geometry at the grasp, stiffness, friction, mass, contents, damage.

An :class:`ObjectSpec` holds everything the contact mechanics (:mod:`letac.physics.contact`)
needs to know about one object; the shipped catalogue (``letac/sim/catalogue/objects.toml``) has
the paper's four training blocks, its ten daily objects, the peeled boiled egg and the
screwdriver, every value with a source or marked as an estimate (``sources``). Users add their
own objects with :func:`load_objects_toml` (schema in ``docs/physics.md``).

Symbols (DESIGN.md section 6 -> code name -> unit):

    W0      width_mm                 object width across the grasp, unloaded          mm
    E_o     elastic_modulus_mpa      Young's modulus of the object (local contact)    MPa = N/mm^2
    nu_o    poisson_ratio            Poisson's ratio                                  -
    phi     compressible_fraction    largest compression as a fraction of W0          -
    m       mass_kg                  mass that moves with the object's shell          kg
    m_c     contents_mass_kg         loose contents (beads) rattling inside           kg
    mu_g    mu_gel                   static friction coefficient with the sensor gel  -
    mu_d    mu_dummy                 static friction coefficient with the dummy finger -
    k_mu    kinetic_friction_ratio   kinetic / static friction                        -
    r_f     relaxation_fraction      share of the force that relaxes (viscoelastic)   -
    tau_r   relaxation_time_s        relaxation time constant                         s
    c_n     damping_n_s_per_mm       normal viscous damping (Kelvin-Voigt)            N s/mm
    F_dmg   damage_force_n           grip force that breaks the object                N
    d_dmg   damage_deformation_mm    compression that breaks (crushes) the object     mm
    t_w     taper_mm_per_mm          d W / d u_z: width change per mm of upward slip  -
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from letac.config import from_mapping, load_toml, require
from letac.errors import ConfigError
from letac.types import SurfaceSpec

__all__ = [
    "CATALOGUE_RESOURCE",
    "DAILY_OBJECTS",
    "TRAINING_BLOCKS",
    "GeometrySpec",
    "ObjectSpec",
    "load_catalogue",
    "load_objects_toml",
    "objects_from_mapping",
]

#: Package resource holding the shipped catalogue.
CATALOGUE_RESOURCE = "sim/catalogue/objects.toml"
#: The paper's four data-collection blocks (Sec. III-D), in order of decreasing stiffness.
TRAINING_BLOCKS: tuple[str, ...] = ("rigid_block", "hard_rubber", "soft_rubber", "gel_block")
#: The paper's ten daily objects (Sec. V-A, Table III), in the paper's order.
DAILY_OBJECTS: tuple[str, ...] = (
    "avocado",
    "bagel",
    "box_of_beads",
    "cracker",
    "onion_ring",
    "oreo",
    "egg",
    "mushroom",
    "tomato",
    "banana",
)


def _finite_positive(value: float) -> bool:
    return math.isfinite(value) and value > 0.0


#: File endings MuJoCo reads as meshes.
MESH_SUFFIXES = (".obj", ".stl")


@dataclass(frozen=True)
class GeometrySpec:
    """An object's own 3-D shape for the rigid-body simulation, instead of one built from its
    ``surface`` and ``width_mm``: a mesh file (OBJ or STL; ``mesh_scale`` converts its units to
    metres, 0.001 for a file in mm) or an MJCF file with a ``<body name="object">`` holding the
    geoms (metres, origin at the grasp point, x horizontal in the pad plane, y across the grasp,
    z up). Paths are relative to the objects file. The contact mechanics and the sensor still
    use ``surface`` and ``width_mm``, so keep them true to the part that meets the pad.
    """

    mesh: str = ""
    mjcf: str = ""
    mesh_scale: float = 0.001

    def __post_init__(self) -> None:
        require(
            bool(self.mesh) != bool(self.mjcf),
            "geometry needs exactly one of mesh (OBJ/STL) or mjcf (MJCF file); give one",
        )
        if self.mesh:
            require(
                Path(self.mesh).suffix.lower() in MESH_SUFFIXES,
                f"geometry.mesh must be an .obj or .stl file, got {self.mesh!r}",
            )
        if self.mjcf:
            require(
                Path(self.mjcf).suffix.lower() == ".xml",
                f"geometry.mjcf must be an .xml file, got {self.mjcf!r}",
            )
        require(_finite_positive(self.mesh_scale), f"geometry.mesh_scale must be > 0, got {self.mesh_scale}")

    def resolved(self, base_dir: Path) -> GeometrySpec:
        """A copy with the file path made absolute against ``base_dir``; the file must exist."""
        name = "mesh" if self.mesh else "mjcf"
        path = Path(getattr(self, name))
        path = path if path.is_absolute() else base_dir / path
        if not path.is_file():
            raise ConfigError(
                f"geometry.{name}: file {str(path)!r} not found; give a path relative to the objects file"
            )
        resolved = str(path.resolve())
        return replace(self, mesh=resolved) if self.mesh else replace(self, mjcf=resolved)


@dataclass(frozen=True)
class ObjectSpec:
    """One graspable object (units in the names; see the module symbol table).

    ``surface`` is the local shape that touches the gel (sensor frame). Stiffness comes from
    ``elastic_modulus_mpa`` through a Hertz-type contact law for the shape, or, when the two
    ``curve_*`` arrays are given, the object's total compression under a grip force follows that
    force-deformation curve (piecewise linear, both sides together) while the modulus still sets
    how the contact spreads. ``mass_kg`` excludes loose ``contents_mass_kg``, which rattle within
    ``contents_clearance_mm`` of the shell (the box of beads). ``slip_limit_mm`` is how far the
    object can slide relative to the fingers before it leaves them (a drop).
    ``taper_mm_per_mm``: how the object's width between the fingers changes when it slides up by
    1 mm relative to them (u_z; positive when the object widens downwards, e.g. a handle held
    butt-end down, so sliding down brings a narrower section between the fingers). ``uncertainty`` is
    the relative 1-sigma spread of modulus, mass and friction used by :meth:`jittered` to vary
    trials. ``sources`` maps field names to where the value comes from ("estimate: ..." where no
    source was found).
    """

    name: str
    width_mm: float
    surface: SurfaceSpec
    mass_kg: float
    elastic_modulus_mpa: float
    mu_gel: float
    mu_dummy: float
    description: str = ""
    poisson_ratio: float = 0.45
    compressible_fraction: float = 0.6
    curve_deformation_mm: tuple[float, ...] = ()
    curve_force_n: tuple[float, ...] = ()
    kinetic_friction_ratio: float = 0.8
    relaxation_fraction: float = 0.0
    relaxation_time_s: float = 1.0
    damping_n_s_per_mm: float = 0.0
    damage_force_n: float | None = None
    damage_deformation_mm: float | None = None
    contents_mass_kg: float = 0.0
    contents_clearance_mm: float = 0.0
    contents_restitution: float = 0.3
    taper_mm_per_mm: float = 0.0
    slip_limit_mm: float = 20.0
    uncertainty: float = 0.1
    geometry: GeometrySpec | None = None
    sources: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require(bool(self.name) and self.name.strip() == self.name, "name must be a non-empty word")
        require(
            _finite_positive(self.width_mm) and self.width_mm <= 110.0,
            f"width_mm must be in (0, 110] (the gripper opens to 110 mm), got {self.width_mm}",
        )
        require(_finite_positive(self.mass_kg), f"mass_kg must be > 0, got {self.mass_kg}")
        require(
            _finite_positive(self.elastic_modulus_mpa),
            f"elastic_modulus_mpa must be > 0, got {self.elastic_modulus_mpa}",
        )
        require(
            math.isfinite(self.poisson_ratio) and 0.0 <= self.poisson_ratio < 0.5,
            f"poisson_ratio must be in [0, 0.5), got {self.poisson_ratio}",
        )
        require(
            math.isfinite(self.compressible_fraction) and 0.0 < self.compressible_fraction <= 1.0,
            f"compressible_fraction must be in (0, 1], got {self.compressible_fraction}",
        )
        for name in ("mu_gel", "mu_dummy"):
            value = getattr(self, name)
            require(math.isfinite(value) and 0.0 <= value <= 3.0, f"{name} must be in [0, 3], got {value}")
        require(
            math.isfinite(self.kinetic_friction_ratio) and 0.0 < self.kinetic_friction_ratio <= 1.0,
            f"kinetic_friction_ratio must be in (0, 1], got {self.kinetic_friction_ratio}",
        )
        require(
            math.isfinite(self.relaxation_fraction) and 0.0 <= self.relaxation_fraction < 1.0,
            f"relaxation_fraction must be in [0, 1), got {self.relaxation_fraction}",
        )
        require(
            _finite_positive(self.relaxation_time_s),
            f"relaxation_time_s must be > 0, got {self.relaxation_time_s}",
        )
        require(
            math.isfinite(self.damping_n_s_per_mm) and self.damping_n_s_per_mm >= 0.0,
            f"damping_n_s_per_mm must be >= 0, got {self.damping_n_s_per_mm}",
        )
        if self.damage_force_n is not None:
            require(
                _finite_positive(self.damage_force_n),
                f"damage_force_n must be > 0, got {self.damage_force_n}",
            )
        if self.damage_deformation_mm is not None:
            require(
                _finite_positive(self.damage_deformation_mm) and self.damage_deformation_mm < self.width_mm,
                f"damage_deformation_mm must be in (0, width_mm), got {self.damage_deformation_mm}",
            )
        require(
            math.isfinite(self.contents_mass_kg) and self.contents_mass_kg >= 0.0,
            f"contents_mass_kg must be >= 0, got {self.contents_mass_kg}",
        )
        require(
            math.isfinite(self.contents_clearance_mm) and self.contents_clearance_mm >= 0.0,
            f"contents_clearance_mm must be >= 0, got {self.contents_clearance_mm}",
        )
        require(
            math.isfinite(self.contents_restitution) and 0.0 <= self.contents_restitution < 1.0,
            f"contents_restitution must be in [0, 1), got {self.contents_restitution}",
        )
        require(
            math.isfinite(self.taper_mm_per_mm) and abs(self.taper_mm_per_mm) <= 1.0,
            f"taper_mm_per_mm must be in [-1, 1], got {self.taper_mm_per_mm}",
        )
        require(_finite_positive(self.slip_limit_mm), f"slip_limit_mm must be > 0, got {self.slip_limit_mm}")
        require(
            math.isfinite(self.uncertainty) and 0.0 <= self.uncertainty <= 0.5,
            f"uncertainty must be in [0, 0.5], got {self.uncertainty}",
        )
        self._check_curve()
        self._check_surface()
        known = {f.name for f in fields(self)}
        for key in self.sources:
            require(key in known or key.startswith("surface."), f"sources.{key}: not a field of the object")

    def _check_curve(self) -> None:
        d, f = self.curve_deformation_mm, self.curve_force_n
        if not d and not f:
            return
        require(
            len(d) == len(f) and len(d) >= 2,
            "curve_deformation_mm and curve_force_n must have the same length (>= 2)",
        )
        require(
            all(math.isfinite(x) for x in d + f) and d[0] == 0.0 and f[0] == 0.0,
            "curve_deformation_mm/curve_force_n must start at (0, 0) and be finite",
        )
        require(
            all(b > a for a, b in itertools.pairwise(d)),
            "curve_deformation_mm must be strictly increasing",
        )
        require(all(b > a for a, b in itertools.pairwise(f)), "curve_force_n must be strictly increasing")
        require(d[-1] < self.width_mm, "curve_deformation_mm must stay below width_mm")

    def _check_surface(self) -> None:
        s = self.surface
        require(_finite_positive(s.radius_mm), f"surface.radius_mm must be > 0, got {s.radius_mm}")
        require(_finite_positive(s.radius2_mm), f"surface.radius2_mm must be > 0, got {s.radius2_mm}")
        require(
            len(s.size_mm) == 2 and all(_finite_positive(v) for v in s.size_mm),
            f"surface.size_mm must be two positive lengths, got {s.size_mm}",
        )
        require(
            math.isfinite(s.fillet_mm) and s.fillet_mm >= 0.0,
            f"surface.fillet_mm must be >= 0, got {s.fillet_mm}",
        )
        require(
            math.isfinite(s.texture_amplitude_mm) and s.texture_amplitude_mm >= 0.0,
            f"surface.texture_amplitude_mm must be >= 0, got {s.texture_amplitude_mm}",
        )
        require(
            _finite_positive(s.texture_wavelength_mm),
            f"surface.texture_wavelength_mm must be > 0, got {s.texture_wavelength_mm}",
        )
        require(math.isfinite(s.axis_deg), f"surface.axis_deg must be finite, got {s.axis_deg}")
        require(
            len(s.reflectance_rgb) == 3
            and all(math.isfinite(v) and 0.0 <= v <= 2.0 for v in s.reflectance_rgb),
            f"surface.reflectance_rgb must be three values in [0, 2] (0: black), got {s.reflectance_rgb}",
        )

    # ------------------------------------------------------------------ helpers
    @property
    def has_curve(self) -> bool:
        """True when a measured force-deformation curve replaces the modulus law."""
        return bool(self.curve_deformation_mm)

    @property
    def reduced_modulus_mpa(self) -> float:
        """E_o' = E_o / (1 - nu_o^2), the object's plane-strain modulus, MPa."""
        return self.elastic_modulus_mpa / (1.0 - self.poisson_ratio**2)

    @property
    def total_mass_kg(self) -> float:
        """Shell plus contents, kg."""
        return self.mass_kg + self.contents_mass_kg

    def jittered(self, rng: np.random.Generator, scale: float = 1.0) -> ObjectSpec:
        """A copy with modulus, mass and friction varied within ``uncertainty`` (log-normal, seeded).

        Friction varies by half the relative spread; widths and damage limits are unchanged.
        """
        if self.uncertainty == 0.0 or scale == 0.0:
            return self
        s = self.uncertainty * scale
        z = rng.standard_normal(4)
        factor = [math.exp(s * float(v)) for v in z]
        curve_f = tuple(v * factor[0] for v in self.curve_force_n)
        return replace(
            self,
            elastic_modulus_mpa=self.elastic_modulus_mpa * factor[0],
            curve_force_n=curve_f,
            mass_kg=self.mass_kg * factor[1],
            mu_gel=min(3.0, self.mu_gel * math.exp(0.5 * s * float(z[2]))),
            mu_dummy=min(3.0, self.mu_dummy * math.exp(0.5 * s * float(z[3]))),
        )


def objects_from_mapping(
    data: dict[str, Any], where: str, *, base_dir: Path | None = None
) -> dict[str, ObjectSpec]:
    """Build objects from the parsed TOML of an objects file (``[objects.<name>]`` tables);
    geometry file paths are resolved against ``base_dir`` (default: the working directory)."""
    unknown = sorted(set(data) - {"schema_version", "objects"})
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r}; valid keys are objects, schema_version")
    version = data.get("schema_version", 1)
    if version != 1:
        raise ConfigError(f"{where}: schema_version {version!r} is not supported; use 1")
    tables = data.get("objects")
    if not isinstance(tables, dict) or not tables:
        raise ConfigError(f"{where}: no [objects.<name>] tables found; add at least one object")
    out: dict[str, ObjectSpec] = {}
    for key, table in tables.items():
        here = f"{where}: objects.{key}"
        if not isinstance(table, dict):
            raise ConfigError(f"{here}: expected a table, got {type(table).__name__}")
        if "name" in table and table["name"] != key:
            raise ConfigError(f"{here}.name: {table['name']!r} differs from the table name; drop it")
        table = {**table, "name": key}
        if isinstance(table.get("surface"), dict) and "kind" not in table["surface"]:
            raise ConfigError(f"{here}.surface: missing required key 'kind'")
        spec = from_mapping(ObjectSpec, table, here)
        if spec.geometry is not None:
            try:
                geometry = spec.geometry.resolved(base_dir if base_dir is not None else Path.cwd())
            except ConfigError as exc:
                raise ConfigError(f"{here}.{exc}") from None
            spec = replace(spec, geometry=geometry)
        out[key] = spec
    return out


def load_objects_toml(path: str | Path) -> dict[str, ObjectSpec]:
    """Objects from a user's TOML file (``--objects FILE``); errors name the file and field.
    Geometry files (``geometry.mesh`` / ``geometry.mjcf``) are found relative to the file."""
    p = Path(path)
    return objects_from_mapping(load_toml(p), str(p), base_dir=p.parent)


def load_catalogue() -> dict[str, ObjectSpec]:
    """The shipped object catalogue (paper's blocks, daily objects, peeled egg, screwdriver)."""
    ref = resources.files("letac").joinpath(CATALOGUE_RESOURCE)
    import tomllib

    with ref.open("rb") as fh:
        data = tomllib.load(fh)
    with resources.as_file(ref) as path:  # the package's folder: the catalogue's geometry files
        return objects_from_mapping(data, "catalogue objects.toml", base_dir=Path(path).parent)
