"""Normal and tangential contact mechanics between the sensor gel, the object and the dummy finger.

Normal direction: the object is squeezed between the sensor finger (an elastomer gel on a rigid
backing) and a rigid dummy finger. Gel and object act as springs in series: for a grip force F
each part takes the approach its own law gives, and the total squeeze is their sum. Curved
surfaces follow Hertz's laws (sphere/ellipsoid: point contact, cylinder: line contact) with the
combined modulus E* = 1 / ((1 - nu_g^2)/E_g + (1 - nu_o^2)/E_o); in a Hertz contact the two bodies'
approaches split in proportion to their compliances, so the gel's share is delta_s E*/E_g' and the
rest is the object flattening against the gel (``conformity``). Flat faces (box, flat) press the
thin gel layer like a Winkler foundation (F = E_g' A delta_g / h) and compress the object through its
width (F = E_o A delta_o / W0). A domed pad (``GelSpec.dome_radius_mm`` R_d finite, as on the
authors' sensor) adds its curvature to the object's: a sphere of radius R_o meets it as one of
R = 1 / (1 / R_o + 1 / R_d), and a flat face as a sphere of R_d (the flat face flattens the dome)
until the contact disc fills the face; the object then also takes the dome's local dent (its
Hertz share of the pair's approach, on the sensor side) besides its compression through the width;
only that local dent spreads the contact at the sensor (the compression through the width moves
the face).
Cylinders ignore the dome (an estimate: their line contact is set by the cylinder's own radius).
The gel is a thin, nearly incompressible layer (nu_g 0.49) bonded to a rigid backing: pressed
over a contact wider than its thickness it cannot thin locally as a Winkler bed would, its
material has to flow out sideways, and it is far stiffer. In the thin-layer limit (lubrication
analogy: the layer's thickness-averaged lateral displacement follows -(h^2 / 12 G) grad p, bonded
at both faces; Johnson, Contact Mechanics, 1985, sec. 5.9) a rigid sphere of radius R pressed a
depth delta_g in carries F = 8 pi G R^2 delta_g^3 / h^3 over a contact of a^2 = 4 R delta_g: the
displaced gel bulges up round the indenter, so the contact is twice as wide in area as the
geometric overlap. Under a soft object's own (parabolic) pressure of radius a_o the layer sinks
delta_g = 2 F h^3 / (3 pi G a_o^4). For a pad modelled so (``GelSpec.layer = "incompressible"``)
these are the curved contacts' thin-layer limits beside the half-space one; the default pad
(``"winkler"``, the built-in synthetic sensor's, on which the simulated experiments run) keeps
the Winkler bed, F = E_g' A delta_g / h, under a rigid or a soft body, and a sensor profile says
which its pad is by which fits the real frames better (docs/sensor.md). The stiffest description
wins, and the footprint the renderer draws, the geometric overlap at the sensor's squeeze
delta_s, counts the gel's indentation doubled in proportion to how much the incompressible layer
decides it; so does the relief the optics see (``ContactPoint.gel_relief_mm``: the contact's
rim is lifted by the bulge as far as its centre is pressed in). Flat faces on a flat pad keep
the Winkler bed (an estimate). How the incompressible layer and a compliant object divide the
overlap across the contact, wavelength by wavelength, is ``letac.physics.gel_compliance``'s:
the law hands the renderer the constants for it (``ContactLaw.compliance``).
The object's total compression saturates at ``compressible_fraction``
of its width (densification: delta_eff = d_max (1 - exp(-delta / d_max))), or follows a measured
force-deformation curve. All laws are evaluated once, on a force grid, into a table of squeeze
versus force, so the 1 kHz step only interpolates (pure Python, no numpy per step).

The consequence DESIGN.md section 6 asks for follows from the laws, not from object names: at
equal force a soft object (small E*) is squeezed far more, so its contact spreads wide
(a = sqrt(R delta_s)) while the gel is dented little (delta_g ~ E*^(1/3)) - a wide shallow patch;
a rigid one dents the gel sharply over a small patch.

Tangential direction: the load on the object (gravity, inertia, contents, external pushes) is
shared by the two fingers in proportion to their friction capacities mu_i F (so both reach full
slip together and the grasp holds iff |T| <= (mu_g + mu_d) F). At the gel, the Cattaneo-Mindlin
solution gives the stick-zone radius c/a = (1 - T_s/(mu_g F))^(1/3) and the tangential
displacement of the stuck gel s = s_max (1 - (1 - T_s/(mu_g F))^(2/3)), s_max = 3 mu_g F/(16 G* a),
which the renderer turns into marker shear and rim lag.

Symbols (paper / DESIGN.md section 6 -> code name -> unit):

    F        force_n              grip (normal) force                            N
    delta    squeeze_mm           total approach of the fingers into the object  mm
    delta_s  sensor_squeeze_mm    approach at the sensor whose overlap is the    mm
                                  footprint (gel, doubled where it bulges, + object)
    delta_g  gel_depth_mm         gel indentation at the deepest point           mm
    G        gel.shear_modulus    gel shear modulus E_g / (2 (1 + nu_g))         MPa
    a        contact_radius_mm    equivalent contact radius at the gel           mm
    E_g      gel.modulus_mpa      gel Young's modulus (XP-565, ~0.994 MPa)       MPa
    E*       reduced_modulus      combined Hertz modulus                         MPa
    G*       shear_modulus        combined Mindlin shear modulus                 MPa
    h        gel.thickness_mm     gel layer thickness                            mm
    R_d      gel.dome_radius_mm   curvature radius of a domed pad (inf: flat)    mm
    T        load_n               tangential load on the object (pad plane)      N
    mu       mu_gel, mu_dummy     static friction coefficients                   -
    c_s      structural_compliance_mm_per_n  fingers + mount + drive, in series  mm/N

Structural compliance: the gripper's width reading is the drive's position; the fingers, the
sensor mount and the drive train deflect under the grip force, so the fingers' approach into the
object is the width change minus c_s F. :data:`FINGER_COMPLIANCE_MM_PER_N` is the value fitted to
the authors' data (see its comment); the same value is used by the data-collection rig and the
evaluation world, so a model trained on collected data meets the same gripper when it is tested.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.physics.objects import ObjectSpec
from letac.types import ContactCompliance, SurfaceKind

FloatArray = NDArray[np.float64]

__all__ = [
    "FINGER_COMPLIANCE_MM_PER_N",
    "GEL_LAYERS",
    "ContactLaw",
    "ContactPoint",
    "GelSpec",
    "mindlin_gel_shear",
    "softer_than_gel",
]

#: Structural compliance of the WSG 50 fingers with the sensor mount, in series with the contact,
#: mm/N (estimate). In the authors' data p_slip falls by ~0.3-0.9 mm per N of tangential load;
#: dividing by 1 / (mu_g + mu_d) newton of grip per newton of load leaves ~0.25-0.75 mm of width
#: per newton of grip, far more than the gel and a rigid 3D-printed block can give (~0.01 mm/N), so
#: the rest is the fingers and drive. The low end of that range is used.
FINGER_COMPLIANCE_MM_PER_N = 0.25
#: The thin-layer laws of the gel pad (module docstring).
GEL_LAYERS: tuple[str, ...] = ("winkler", "incompressible")


@dataclass(frozen=True)
class GelSpec:
    """The sensor elastomer and pad.

    ``modulus_mpa``: XP-565 silicone, Shore A 27, ~0.9942 MPa (paper Sec. III-D, citing the
    maker's data sheet and a Shore-to-modulus conversion). ``poisson_ratio`` 0.49: silicone
    elastomers are nearly incompressible (estimate). ``thickness_mm`` 2.5: typical GelSight gel
    layer (estimate). ``pad_size_mm`` (x, y) 18.6 x 14.3 mm: GelSight Mini sensing area (maker's
    data sheet). ``dome_radius_mm``: curvature radius of a domed pad, inf for a flat one (the
    default; a sensor profile that measured a dome sets it, see docs/sensor.md). ``layer``: how
    the thin layer bears a curved contact (:data:`GEL_LAYERS`, module docstring): "winkler" (the
    default) or "incompressible" (a sensor profile that fits better with it sets it).
    """

    modulus_mpa: float = 0.9942
    poisson_ratio: float = 0.49
    thickness_mm: float = 2.5
    pad_size_mm: tuple[float, float] = (18.6, 14.3)
    dome_radius_mm: float = math.inf
    layer: str = "winkler"

    def __post_init__(self) -> None:
        require(self.modulus_mpa > 0.0, f"gel modulus_mpa must be > 0, got {self.modulus_mpa}")
        require(
            0.0 <= self.poisson_ratio < 0.5,
            f"gel poisson_ratio must be in [0, 0.5), got {self.poisson_ratio}",
        )
        require(self.thickness_mm > 0.0, f"gel thickness_mm must be > 0, got {self.thickness_mm}")
        require(
            all(v > 0.0 for v in self.pad_size_mm),
            f"gel pad_size_mm must be positive, got {self.pad_size_mm}",
        )
        require(
            self.dome_radius_mm >= 1.0 and not math.isnan(self.dome_radius_mm),
            f"gel dome_radius_mm must be >= 1 mm (inf: a flat pad), got {self.dome_radius_mm}",
        )
        require(
            self.layer in GEL_LAYERS, f"gel layer must be one of {', '.join(GEL_LAYERS)}, got {self.layer!r}"
        )

    @property
    def reduced_modulus_mpa(self) -> float:
        """E_g' = E_g / (1 - nu_g^2), the plane-strain modulus, MPa."""
        return self.modulus_mpa / (1.0 - self.poisson_ratio**2)

    @property
    def shear_modulus_mpa(self) -> float:
        """G_g = E_g / (2 (1 + nu_g)), MPa."""
        return self.modulus_mpa / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def incompressible(self) -> bool:
        """True for a pad that bears curved contacts as a thin incompressible layer, flowing out
        sideways rather than thinning locally (module docstring)."""
        return self.layer == "incompressible"


def softer_than_gel(obj: ObjectSpec, gel: GelSpec | None = None) -> bool:
    """True for objects in the 'softer than the gel' regime: the object's plane-strain modulus
    below the gel's (default gel: XP-565, ~1 MPa), so the object, not the gel, takes most of the
    squeeze (the wide shallow patch of DESIGN.md section 6)."""
    return obj.reduced_modulus_mpa < (gel if gel is not None else GelSpec()).reduced_modulus_mpa


@dataclass(frozen=True, slots=True)
class ContactPoint:
    """The normal contact state at one grip force (all from the table of :class:`ContactLaw`).

    ``gel_relief_mm`` is what the optics see of the gel's dent: how far its deepest point lies
    below the contact's rim, the indentation ``gel_depth_mm`` plus the lift of the bulge an
    incompressible layer raises round the contact (the two are equal on a half-space or a
    Winkler bed); it is the depth the renderer is given (``ContactPatch.gel_depth_mm``)."""

    force_n: float
    squeeze_mm: float
    sensor_squeeze_mm: float
    gel_depth_mm: float
    object_compression_mm: float
    contact_radius_mm: float
    conformity: float
    gel_relief_mm: float


def mindlin_gel_shear(
    load_n: float, capacity_n: float, shear_compliance_max_mm: float
) -> tuple[float, float]:
    """Cattaneo-Mindlin partial slip: (stick ratio c/a, tangential gel displacement in mm).

    ``load_n`` is the tangential load on the gel contact, ``capacity_n`` its friction capacity
    mu F, ``shear_compliance_max_mm`` the displacement at full slip, 3 mu F / (16 G* a).
    """
    if capacity_n <= 0.0:
        return 0.0, 0.0
    ratio = min(abs(load_n) / capacity_n, 1.0)
    rest = 1.0 - ratio
    return rest ** (1.0 / 3.0), shear_compliance_max_mm * (1.0 - rest ** (2.0 / 3.0))


@dataclass(frozen=True, slots=True)
class _ContactShape:
    """The contact's footprint on the pad: a curved surface of equivalent radius ``r_eq_mm`` (a
    line contact of ``length_mm`` for cylinders), or a flat face (``r_eq_mm`` inf) of ``area_mm2``."""

    r_eq_mm: float
    length_mm: float = 0.0
    area_mm2: float = 0.0
    max_radius_mm: float = math.inf

    def torsion_arm_mm(self, radius_mm: float) -> float:
        """rho (mm) in the contact's largest friction torque about its normal, M = mu F rho, for
        the contact of equivalent radius ``radius_mm``: a Hertzian disc 3 pi a / 16 (Johnson,
        Contact Mechanics, 1985, sec. 7.2), a flat face pressing uniformly 2 a / 3, a line
        contact of length L (width negligible) L / 4."""
        if self.length_mm > 0.0:
            return 0.25 * self.length_mm
        if math.isinf(self.r_eq_mm):
            return 2.0 * radius_mm / 3.0
        return 3.0 * math.pi * radius_mm / 16.0

    def radius_mm(self, sensor_squeeze_mm: FloatArray) -> FloatArray:
        """Equivalent contact radius a (mm) at the sensor's squeeze delta_s (mm), at most
        ``max_radius_mm`` (a flat face on a domed pad: the face's own equivalent radius)."""
        if math.isinf(self.r_eq_mm):
            return np.full_like(sensor_squeeze_mm, math.sqrt(self.area_mm2 / math.pi))
        if self.length_mm > 0.0:
            # equivalent radius of the strip 2 b x L, b = sqrt(2 R delta_s) (geometric overlap)
            strip = np.sqrt(2.0 * self.r_eq_mm * sensor_squeeze_mm)
            return np.asarray(np.sqrt(2.0 * strip * self.length_mm / math.pi))
        return np.asarray(np.minimum(np.sqrt(self.r_eq_mm * sensor_squeeze_mm), self.max_radius_mm))


class ContactLaw:
    """Force <-> squeeze relation for one object in the gripper, tabulated on a force grid.

    ``force_at(squeeze_mm)`` (elastic, instantaneous) and ``point_at_force(force_n)`` are pure
    Python interpolations (microseconds), so they can run every 1 ms step and inside the
    gripper's force-limit search: on one scalar ``np.interp`` costs 4.6 us against 1.4 us here
    (measured on the tomato's table), and they run several times per simulated millisecond.
    The table is built with numpy once, from the closed-form laws
    in the module docstring. ``structural_compliance_mm_per_n`` (c_s, mm/N, default 0: the bare
    contact) adds the fingers' and drive's deflection c_s F to the total squeeze only; the sensor's
    squeeze, the gel depth and the contact radius at a given force are unchanged by it.
    """

    _N_GRID = 500
    _F_MIN_N = 1e-5
    _F_MAX_N = 2000.0

    def __init__(
        self,
        obj: ObjectSpec,
        gel: GelSpec | None = None,
        center_mm: tuple[float, float] = (0.0, 0.0),
        *,
        structural_compliance_mm_per_n: float = 0.0,
    ) -> None:
        require(
            math.isfinite(structural_compliance_mm_per_n) and structural_compliance_mm_per_n >= 0.0,
            f"structural_compliance_mm_per_n must be >= 0, got {structural_compliance_mm_per_n}",
        )
        self.obj = obj
        self.gel = gel if gel is not None else GelSpec()
        #: c_s, mm/N: added to the total squeeze (the fingers' approach), not to the sensor's.
        self.structural_compliance_mm_per_n = float(structural_compliance_mm_per_n)
        g = self.gel
        e_g = g.reduced_modulus_mpa
        e_o = obj.reduced_modulus_mpa
        e_star = 1.0 / (1.0 / e_g + 1.0 / e_o)
        g_g = g.shear_modulus_mpa
        g_o = obj.elastic_modulus_mpa / (2.0 * (1.0 + obj.poisson_ratio))
        #: Mindlin combined shear modulus G* = 1 / ((2 - nu_g)/G_g + (2 - nu_o)/G_o), MPa.
        self.shear_modulus_mpa = 1.0 / ((2.0 - g.poisson_ratio) / g_g + (2.0 - obj.poisson_ratio) / g_o)
        #: The gel's share of the pair's tangential displacement, ((2 - nu_g)/G_g) G*: each body's
        #: surface moves in proportion to its own tangential compliance (Johnson, Contact
        #: Mechanics, 1985, ch. 7), so a block as soft as the gel carries half of it.
        self.gel_shear_share = (2.0 - g.poisson_ratio) / g_g * self.shear_modulus_mpa
        self.reduced_modulus_mpa = e_star
        #: How the renderer divides the overlap between gel and object by wavelength
        #: (``ContactPatch.compliance``, ``letac.physics.gel_compliance``): on a pad that bears
        #: load as an incompressible layer, the gel's and the object's elastic constants; None on
        #: a Winkler pad (the renderer dents the gel by the one share d_g / delta_s).
        self.compliance: ContactCompliance | None = (
            ContactCompliance(
                gel_modulus_mpa=g.modulus_mpa,
                gel_poisson_ratio=g.poisson_ratio,
                gel_thickness_mm=g.thickness_mm,
                object_modulus_mpa=e_o,
            )
            if g.incompressible
            else None
        )
        force = np.concatenate([[0.0], np.geomspace(self._F_MIN_N, self._F_MAX_N, self._N_GRID)])
        gel_depth, footprint, obj_side, local_dent, contact = self._gel_and_object_laws(
            force, e_o, e_star, center_mm
        )
        obj_eff = self._object_compression(force, obj_side)
        # The dummy finger presses the object by the same law as the sensor finger, so each side
        # takes half of the object's compression; on a domed pad only the dome's local dent in the
        # object shapes the contact (the block's compression through its width moves its face).
        sensor_obj_eff = 0.5 * obj_eff if local_dent is None else np.minimum(local_dent, 0.5 * obj_eff)
        # the approach whose geometric overlap is the footprint (the bulging layer's doubled)
        sensor_total = footprint * gel_depth + sensor_obj_eff
        total = gel_depth + obj_eff + self.structural_compliance_mm_per_n * force
        radius = contact.radius_mm(sensor_total)
        self._shape = contact
        with np.errstate(invalid="ignore", divide="ignore"):
            conformity = np.where(sensor_total > 0, sensor_obj_eff / sensor_total, 0.0)
        conformity[0] = conformity[1]
        # strictly increasing squeeze for interpolation
        total = np.maximum.accumulate(total) + np.arange(total.size) * 1e-12
        self._force = force.tolist()
        self._squeeze = total.tolist()
        self._sensor = sensor_total.tolist()
        self._gel = gel_depth.tolist()
        self._relief = (footprint * gel_depth).tolist()
        self._obj = obj_eff.tolist()
        self._radius = radius.tolist()
        self._conformity = conformity.tolist()
        #: Largest tabulated squeeze, mm (beyond it the force is extrapolated linearly).
        self.max_squeeze_mm = self._squeeze[-1]
        n = len(self._force)
        self._end_slope = (self._force[n - 1] - self._force[n - 2]) / (
            self._squeeze[n - 1] - self._squeeze[n - 2]
        )

    def _gel_and_object_laws(
        self, force: FloatArray, e_o: float, e_star: float, center_mm: tuple[float, float]
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray | None, _ContactShape]:
        """On the force grid (N): the gel's indentation (mm), the factor (1-2) by which the gel's
        indentation counts in the footprint (2 where the incompressible layer decides it), the
        object's compression per side
        against a rigid flat (mm, before densification), the object's own dent at the sensor
        contact where it differs from that (a flat face on a domed pad; None otherwise) and the
        contact's shape, by surface kind."""
        obj, g = self.obj, self.gel
        s = obj.surface
        kind = s.kind
        pad_x, pad_y = g.pad_size_mm
        h = g.thickness_mm
        e_g = g.reduced_modulus_mpa
        dome = g.dome_radius_mm
        dent_at_contact: FloatArray | None = None
        incompressible: tuple[FloatArray, FloatArray] | None = None  # curved contacts only
        with np.errstate(divide="ignore", invalid="ignore"):
            if kind in (SurfaceKind.SPHERE, SurfaceKind.ELLIPSOID):
                ellipsoid = kind is SurfaceKind.ELLIPSOID
                r_obj = math.sqrt(s.radius_mm * s.radius2_mm) if ellipsoid else s.radius_mm
                r_eq = 1.0 / (1.0 / r_obj + 1.0 / dome)
                shape = _ContactShape(r_eq)
                # object against a rigid flat, per side (Hertz: F = 4/3 E' sqrt(R) delta^(3/2))
                obj_side = (3.0 * force / (4.0 * e_o * math.sqrt(r_eq))) ** (2.0 / 3.0)
                # gel as a half-space, its Hertz share of the pair's approach
                pair = (3.0 * force / (4.0 * e_star * math.sqrt(r_eq))) ** (2.0 / 3.0)
                gel_half_space = pair * e_star / e_g
                # gel as a thin layer (Winkler) under the object's own pressure, p0 = 3F / (2 pi a^2)
                p_peak = 3.0 * force / (2.0 * math.pi * r_eq * np.maximum(obj_side, 1e-300))
                gel_layer_soft = p_peak * h / e_g
                # gel as a thin layer under a rigid sphere: F = pi E' R delta^2 / h
                gel_layer_rigid = np.sqrt(force * h / (math.pi * e_g * r_eq))
                incompressible = self._incompressible_layer(force, r_eq, obj_side)
            elif kind is SurfaceKind.CYLINDER:
                r_eq = s.radius_mm
                length = min(s.size_mm[0], math.hypot(pad_x, pad_y))
                shape = _ContactShape(r_eq, length_mm=length)
                # line contact, approach taken linear in F: F = (pi/4) E' L delta
                obj_side = force / (0.25 * math.pi * e_o * length)
                pair = force / (0.25 * math.pi * e_star * length)
                gel_half_space = pair * e_star / e_g
                half_width = np.sqrt(4.0 * force * r_eq / (math.pi * length * e_o))
                p_peak = 2.0 * force / (math.pi * np.maximum(half_width, 1e-300) * length)
                gel_layer_soft = p_peak * h / e_g
                # thin layer under a rigid cylinder: F = (4/3) E' L sqrt(2R) delta^(3/2) / h
                gel_layer_rigid = (3.0 * force * h / (4.0 * e_g * length * math.sqrt(2.0 * r_eq))) ** (
                    2.0 / 3.0
                )
            elif math.isfinite(dome):  # BOX, FLAT on a domed pad: the face flattens the dome
                area = self._flat_overlap_mm2(s.size_mm, center_mm, s.axis_deg)
                shape = _ContactShape(dome, max_radius_mm=math.sqrt(area / math.pi))
                pair = (3.0 * force / (4.0 * e_star * math.sqrt(dome))) ** (2.0 / 3.0)
                gel_half_space = pair * e_star / e_g
                # the dome's dent in the object: its Hertz share of the pair's approach; on an
                # incompressible pad, far stiffer than a half-space, its own Hertz dent against
                # the dome (springs in series)
                if g.incompressible:
                    local_dent = (3.0 * force / (4.0 * e_o * math.sqrt(dome))) ** (2.0 / 3.0)
                else:
                    local_dent = pair - gel_half_space
                a_obj_sq = dome * np.maximum(local_dent, 1e-300)
                p_peak = 3.0 * force / (2.0 * math.pi * a_obj_sq)
                # a conforming face cannot spread the load beyond the face itself
                gel_layer_soft = np.maximum(p_peak, force / area) * h / e_g
                gel_layer_rigid = np.sqrt(force * h / (math.pi * e_g * dome))
                # the face bounds the object's spread of the load
                dent_in_face = np.minimum(local_dent, area / (math.pi * dome))
                incompressible = self._incompressible_layer(force, dome, dent_in_face)
                # through the width (uniaxial), half per side, plus half the local dent per side
                obj_side = 0.5 * force * obj.width_mm / (obj.elastic_modulus_mpa * area) + 0.5 * local_dent
                dent_at_contact = local_dent
            else:  # BOX, FLAT: flat face on the thin gel layer
                area = self._flat_overlap_mm2(s.size_mm, center_mm, s.axis_deg)
                shape = _ContactShape(math.inf, area_mm2=area)
                gel_layer_soft = force * h / (e_g * area)
                gel_half_space = gel_layer_rigid = np.full_like(force, math.inf)
                # the object compresses through its width (uniaxial), half per side
                obj_side = 0.5 * force * obj.width_mm / (obj.elastic_modulus_mpa * area)
            # the stiffest description of the gel wins (harmonic blend of the limits); the
            # incompressible layer's share of the blend doubles the gel's part of the footprint
            footprint = np.ones_like(force)
            if incompressible is not None and g.incompressible:
                weight = incompressible[0] ** -2 + incompressible[1] ** -2
                inverse = gel_half_space**-2 + weight
                footprint = 1.0 + weight / inverse
            else:
                inverse = gel_half_space**-2 + gel_layer_soft**-2 + gel_layer_rigid**-2
            gel_depth = inverse**-0.5
        gel_depth[0] = 0.0
        footprint[0] = footprint[1]
        return gel_depth, footprint, obj_side, dent_at_contact, shape

    def _incompressible_layer(
        self, force: FloatArray, radius_mm: float, object_dent_mm: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The gel's depth limits (mm) on the force grid as a thin incompressible layer bonded to
        its backing (module docstring): under a rigid body of curvature radius R = ``radius_mm``,
        delta_g = (F h^3 / (8 pi G R^2))^(1/3); under a soft body's own (parabolic) Hertz
        pressure over a_o^2 = R delta_o, its dent ``object_dent_mm`` against a rigid counterpart,
        delta_g = 2 F h^3 / (3 pi G a_o^4)."""
        h = self.gel.thickness_mm
        g = self.gel.shear_modulus_mpa
        rigid = (force * h**3 / (8.0 * math.pi * g * radius_mm**2)) ** (1.0 / 3.0)
        a_sq = np.maximum(radius_mm * object_dent_mm, 1e-300)
        soft = 2.0 * force * h**3 / (3.0 * math.pi * g * a_sq * a_sq)
        return rigid, soft

    def _object_compression(self, force: FloatArray, obj_side: FloatArray) -> FloatArray:
        """The object's total compression (both sides, mm) on the force grid: the closed-form law
        (twice ``obj_side``) or the measured force-deformation curve (continued with its last
        segment's slope), saturating at ``compressible_fraction`` of the width (densification)."""
        obj = self.obj
        obj_comp = obj_side + obj_side
        if obj.has_curve:
            obj_comp = np.interp(
                force,
                np.asarray(obj.curve_force_n),
                np.asarray(obj.curve_deformation_mm),
                right=np.nan,
            )
            # beyond the last point: continue with the last segment's slope
            d, f = obj.curve_deformation_mm, obj.curve_force_n
            slope = (d[-1] - d[-2]) / (f[-1] - f[-2])
            beyond = np.isnan(obj_comp)
            obj_comp[beyond] = d[-1] + (force[beyond] - f[-1]) * slope
        d_max = obj.compressible_fraction * obj.width_mm
        return np.asarray(d_max * (1.0 - np.exp(-obj_comp / d_max)))

    def _flat_overlap_mm2(
        self, size_mm: tuple[float, float], center_mm: tuple[float, float], axis_deg: float
    ) -> float:
        """Area of the flat face that lies on the pad (face rotated by ``axis_deg``, bounding box)."""
        pad_x, pad_y = self.gel.pad_size_mm
        c, s_ = abs(math.cos(math.radians(axis_deg))), abs(math.sin(math.radians(axis_deg)))
        ex = size_mm[0] * c + size_mm[1] * s_
        ey = size_mm[0] * s_ + size_mm[1] * c
        ox = min(pad_x / 2, center_mm[0] + ex / 2) - max(-pad_x / 2, center_mm[0] - ex / 2)
        oy = min(pad_y / 2, center_mm[1] + ey / 2) - max(-pad_y / 2, center_mm[1] - ey / 2)
        # at least a sliver of 1 mm x 1 mm so the law stays finite for an edge contact
        return max(ox, 1.0) * max(oy, 1.0)

    def force_at(self, squeeze_mm: float) -> float:
        """Elastic (instantaneous) grip force in N at a total squeeze in mm (0 for no contact)."""
        if squeeze_mm <= 0.0:
            return 0.0
        sq = self._squeeze
        if squeeze_mm >= sq[-1]:
            return self._force[-1] + (squeeze_mm - sq[-1]) * self._end_slope
        i = bisect.bisect_right(sq, squeeze_mm)
        s0 = sq[i - 1]
        f0 = self._force[i - 1]
        return f0 + (self._force[i] - f0) * (squeeze_mm - s0) / (sq[i] - s0)

    def squeeze_at(self, force_n: float) -> float:
        """Inverse of :meth:`force_at`: total squeeze in mm at a grip force in N."""
        if force_n <= 0.0:
            return 0.0
        fo = self._force
        if force_n >= fo[-1]:
            return self._squeeze[-1] + (force_n - fo[-1]) / self._end_slope
        i = bisect.bisect_right(fo, force_n)
        f0 = fo[i - 1]
        w = (force_n - f0) / (fo[i] - f0)
        return self._squeeze[i - 1] + w * (self._squeeze[i] - self._squeeze[i - 1])

    def point_at_force(self, force_n: float) -> ContactPoint:
        """Everything about the normal contact at grip force ``force_n`` (interpolated)."""
        fo = self._force
        f = min(max(force_n, 0.0), fo[-1])
        i = min(max(bisect.bisect_right(fo, f), 1), len(fo) - 1)
        f0 = fo[i - 1]
        w = (f - f0) / (fo[i] - f0)

        def lerp(arr: list[float]) -> float:
            return arr[i - 1] + w * (arr[i] - arr[i - 1])

        return ContactPoint(
            force_n=force_n,
            squeeze_mm=lerp(self._squeeze),
            sensor_squeeze_mm=lerp(self._sensor),
            gel_depth_mm=lerp(self._gel),
            gel_relief_mm=lerp(self._relief),
            object_compression_mm=lerp(self._obj),
            contact_radius_mm=lerp(self._radius),
            conformity=lerp(self._conformity),
        )

    def torsion_arm_mm(self, force_n: float) -> float:
        """rho (mm): the contact's largest friction torque about the pad normal at ``force_n`` is
        mu F rho (see ``_ContactShape.torsion_arm_mm``; 0 without contact)."""
        if force_n <= 0.0:
            return 0.0
        return self._shape.torsion_arm_mm(self.point_at_force(force_n).contact_radius_mm)

    def shear_compliance_max_mm(self, force_n: float, contact_radius_mm: float) -> float:
        """The gel surface's Mindlin displacement at full slip, mm: the pair's relative
        displacement 3 mu_g F / (16 G* a) times the gel's share of it, :attr:`gel_shear_share`."""
        if force_n <= 0.0 or contact_radius_mm <= 0.0:
            return 0.0
        pair = 3.0 * self.obj.mu_gel * force_n / (16.0 * self.shear_modulus_mpa * contact_radius_mm)
        return pair * self.gel_shear_share
