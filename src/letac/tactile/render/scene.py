"""Static grasp scenes for single rendered frames: an object held at a width, with a side load.

The dynamic simulator (:mod:`letac.sim.world`) produces a :class:`~letac.types.ContactPatch`
every step; for one picture (``letac sim render``, the docs' real-vs-sim figure) we need the
same patch for a static grasp. This module builds it from the physics helper's contact law
(:class:`letac.physics.contact.ContactLaw`) and Cattaneo-Mindlin shear
(:func:`letac.physics.contact.mindlin_gel_shear`), sharing the tangential load between the two
fingers in proportion to their friction capacities as the world does.

Symbols (DESIGN.md section 6 -> code name -> unit):

=====  ==========================  ====
W      ``width_mm``                mm, finger-pad distance
W0     ``obj.width_mm``            mm, unloaded object width
F      ``normal_force_n``          N, grip force from the contact law at squeeze W0 - W
T      ``tangential_load_n``       N, side load on the object (gravity, a push)
T_g    (gel share of T)            N, T mu_g / (mu_g + mu_d)
c/a    ``stick_ratio``             -
=====  ==========================  ====
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from letac.errors import InputError
from letac.physics.contact import ContactLaw, GelSpec, mindlin_gel_shear
from letac.physics.objects import ObjectSpec
from letac.types import ContactPatch

__all__ = ["StaticGrasp", "patch_at_force", "patch_at_width"]


@dataclass(frozen=True, slots=True)
class StaticGrasp:
    """A static grasp and what it does to the gel: the patch plus a few facts for reports."""

    patch: ContactPatch | None
    normal_force_n: float
    gel_load_n: float
    gross_slip: bool


def _shear_patch(
    obj: ObjectSpec,
    law: ContactLaw,
    force_n: float,
    tangential_load_n: float,
    direction_deg: float,
    centre_mm: tuple[float, float],
) -> StaticGrasp:
    point = law.point_at_force(force_n)
    mu_total = obj.mu_gel + obj.mu_dummy
    gel_load = abs(tangential_load_n) * obj.mu_gel / mu_total if mu_total > 0.0 else 0.0
    capacity = obj.mu_gel * force_n
    s_max = law.shear_compliance_max_mm(force_n, point.contact_radius_mm)
    gross = gel_load > capacity
    if gross:
        stick, shear = 0.0, s_max
    else:
        stick, shear = mindlin_gel_shear(gel_load, capacity, s_max)
    sign = 1.0 if tangential_load_n >= 0.0 else -1.0
    ux = sign * math.cos(math.radians(direction_deg))
    uy = sign * math.sin(math.radians(direction_deg))
    patch = ContactPatch(
        surface=obj.surface,
        gel_depth_mm=point.gel_depth_mm,
        squeeze_mm=point.sensor_squeeze_mm,
        conformity=min(max(point.conformity, 0.0), 1.0),
        center_mm=centre_mm,
        shear_mm=(shear * ux, shear * uy),
        stick_ratio=stick,
        normal_force_n=force_n,
        shear_force_n=(gel_load * ux, gel_load * uy),
        gel_dome_radius_mm=law.gel.dome_radius_mm,
        compliance=law.compliance,
        contact_modulus_mpa=law.reduced_modulus_mpa,
    )
    return StaticGrasp(patch=patch, normal_force_n=force_n, gel_load_n=gel_load, gross_slip=gross)


def patch_at_force(
    obj: ObjectSpec,
    force_n: float,
    *,
    tangential_load_n: float = 0.0,
    direction_deg: float = 90.0,
    centre_mm: tuple[float, float] = (0.0, 0.0),
    gel: GelSpec | None = None,
) -> StaticGrasp:
    """The gel contact of ``obj`` gripped with ``force_n`` under a side load along ``direction_deg``
    (on the gel pad ``gel``, default the flat XP-565 layer).

    ``direction_deg`` is measured in the pad frame (x right, y down): 90 points down, like gravity.
    """
    if not math.isfinite(force_n) or force_n < 0.0:
        raise InputError(f"grip force must be a finite value >= 0 N, got {force_n}")
    if force_n == 0.0:
        return StaticGrasp(patch=None, normal_force_n=0.0, gel_load_n=0.0, gross_slip=False)
    law = ContactLaw(obj, gel, center_mm=centre_mm)
    return _shear_patch(obj, law, force_n, tangential_load_n, direction_deg, centre_mm)


def patch_at_width(
    obj: ObjectSpec,
    width_mm: float,
    *,
    tangential_load_n: float = 0.0,
    direction_deg: float = 90.0,
    centre_mm: tuple[float, float] = (0.0, 0.0),
    gel: GelSpec | None = None,
) -> StaticGrasp:
    """The gel contact of ``obj`` held at finger distance ``width_mm`` (no contact when wider),
    on the gel pad ``gel`` (default the flat XP-565 layer).

    The grip force is the contact law's elastic force at squeeze ``obj.width_mm - width_mm``
    (gel, object and dummy finger in series).
    """
    if not math.isfinite(width_mm) or width_mm < 0.0:
        raise InputError(f"width must be a finite value >= 0 mm, got {width_mm}")
    law = ContactLaw(obj, gel, center_mm=centre_mm)
    squeeze = obj.width_mm - width_mm
    force = law.force_at(squeeze) if squeeze > 0.0 else 0.0
    if force <= 0.0:
        return StaticGrasp(patch=None, normal_force_n=0.0, gel_load_n=0.0, gross_slip=False)
    return _shear_patch(obj, law, force, tangential_load_n, direction_deg, centre_mm)
