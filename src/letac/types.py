"""Shared vocabulary: frozen dataclasses passed between layers, with units in field names.

Conventions (DESIGN.md section 2): gripper width in mm (distance between the finger pads),
velocity in mm/s (closing is negative), force in N, time in s. Images are ``uint8`` arrays of
shape (H, W, 3), RGB. Sensor-plane coordinates are pixels (x to the right, y down) or mm from
the pad centre with the same axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "NEAR_GAP_MAX_MM",
    "ContactCompliance",
    "ContactPatch",
    "GripperState",
    "Observation",
    "PlannedTrajectory",
    "SurfaceKind",
    "SurfaceSpec",
    "TactileFeatures",
    "TactileFrame",
    "TactileTruth",
    "WidthCommand",
    "near_patch",
]

#: The widest gap (mm) between an object and the gel at which a :class:`ContactPatch` still
#: describes the object (a *near* patch: it touches nothing, but a sensor profile darkens the
#: view where the object lies within its ``darkening_gap_mm``, at most this, of the gel).
NEAR_GAP_MAX_MM = 5.0


@dataclass(frozen=True, slots=True)
class GripperState:
    """What a parallel gripper reports at one instant.

    ``force_n`` is the gripper's own grip-force reading (noisy, as the WSG 50's motor-current
    estimate is); ``width_mm`` is the finger-pad distance.
    """

    time_s: float
    width_mm: float
    speed_mm_s: float
    force_n: float


@dataclass(frozen=True, slots=True)
class WidthCommand:
    """A position goal for the gripper: reach ``width_mm``, moving at most at ``speed_mm_s``.

    ``speed_mm_s`` of ``None`` lets the gripper use its configured default speed.
    """

    width_mm: float
    speed_mm_s: float | None = None


class SurfaceKind(StrEnum):
    """Local geometry of an object's surface where it touches the gel."""

    SPHERE = "sphere"
    CYLINDER = "cylinder"
    BOX = "box"
    ELLIPSOID = "ellipsoid"
    FLAT = "flat"


@dataclass(frozen=True, slots=True)
class SurfaceSpec:
    """Geometry of the object surface that presses into the gel (sensor frame, mm).

    ``radius_mm`` is the curvature radius for spheres and cylinders (and the larger semi-axis
    curvature radius for ellipsoids, with ``radius2_mm`` the other); ``size_mm`` the footprint
    (x, y extent) for boxes and flats and the length of a cylinder; ``fillet_mm`` the edge
    rounding of a box; ``axis_deg`` the in-plane orientation of a cylinder axis or box edge;
    ``texture_amplitude_mm`` and ``texture_wavelength_mm`` a random surface texture drawn from
    ``texture_seed`` (0 amplitude: smooth). ``reflectance_rgb`` is how much light the object
    returns through the sensor's coating, per channel, relative to the coating itself: 0 for a
    black object (the default; the darkening a sensor profile measures is a black block's),
    1 for one as bright as the coating (no darkening), above 1 for a brighter one.
    """

    kind: SurfaceKind
    radius_mm: float = 10.0
    radius2_mm: float = 10.0
    size_mm: tuple[float, float] = (20.0, 20.0)
    fillet_mm: float = 1.0
    axis_deg: float = 0.0
    texture_amplitude_mm: float = 0.0
    texture_wavelength_mm: float = 1.0
    texture_seed: int = 0
    reflectance_rgb: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class ContactCompliance:
    """The elastic constants by which the gel and the object share a contact's overlap,
    wavelength by wavelength (``letac.physics.gel_compliance``).

    ``gel_modulus_mpa`` is the gel's Young's modulus E_g (MPa), ``gel_poisson_ratio`` its nu_g,
    ``gel_thickness_mm`` the thickness h of the layer bonded to the sensor's rigid backing;
    ``object_modulus_mpa`` is the object's plane-strain modulus E'_o = E_o / (1 - nu_o^2) (MPa;
    inf: rigid).
    """

    gel_modulus_mpa: float
    gel_poisson_ratio: float
    gel_thickness_mm: float
    object_modulus_mpa: float

    def __post_init__(self) -> None:
        if not (
            self.gel_modulus_mpa > 0.0 and self.gel_thickness_mm > 0.0 and 0.0 <= self.gel_poisson_ratio < 0.5
        ):
            raise ValueError(
                "ContactCompliance needs gel_modulus_mpa > 0, gel_thickness_mm > 0 and gel_poisson_ratio "
                f"in [0, 0.5), got {self.gel_modulus_mpa}, {self.gel_thickness_mm}, {self.gel_poisson_ratio}"
            )
        if not self.object_modulus_mpa > 0.0:
            raise ValueError(
                "ContactCompliance.object_modulus_mpa must be > 0 (inf: rigid), "
                f"got {self.object_modulus_mpa}"
            )


@dataclass(frozen=True, slots=True)
class ContactPatch:
    """Everything the optics (renderer) need from the mechanics (physics) for one frame.

    The gel surface's deepest point lies ``gel_depth_mm`` below the contact's rim (its
    indentation, plus the lift of the bulge a thin incompressible gel raises round the contact:
    ``letac.physics.contact.ContactPoint.gel_relief_mm``). ``squeeze_mm`` is the
    total approach of object and gel (gel share + object share, springs in series); it sets how
    far the contact spreads. ``conformity`` in [0, 1] says how much the object flattens against
    the gel: 0 for a rigid object (the gel takes the object's shape), towards 1 for an object
    softer than the gel (a wide, shallow dent with soft edges). ``center_mm`` is the contact
    centre on the pad. ``shear_mm`` is the tangential displacement of the stuck part of the gel
    surface; ``stick_ratio`` in [0, 1] the radius of the stick zone over the contact radius
    (Cattaneo-Mindlin: 1 = full stick, 0 = gross slip); ``slip_mm`` the accumulated gross slip of
    the object over the gel (moves its texture). Forces are those the gel carries.
    ``gel_dome_radius_mm`` is the curvature radius of a domed gel pad (inf: flat): the gap
    between pad and object is the object's height plus the dome's sag about the contact point.
    ``twist_rad`` is the turn of the gel surface's stuck region about the contact centre under
    the torque the object puts on the pad (positive from pad x towards pad y, as the image's).
    ``compliance`` (None: the default) makes the renderer divide the overlap between the gel
    and the object by wavelength with these constants (``letac.physics.gel_compliance``)
    instead of by the one share ``gel_depth_mm / squeeze_mm``; the contact law gives it for a
    pad that bears load as an incompressible layer. ``contact_modulus_mpa`` is E*, the gel's and
    the object's plane-strain moduli in series (the contact law's ``reduced_modulus_mpa``): with
    the normal force it sets how much of a surface texture the gel fills
    (``letac.physics.rough_contact``); 0 (unknown) lets the texture's highest asperities alone
    touch.

    A *near* patch (``gel_depth_mm`` 0, ``squeeze_mm`` <= 0) is an object that does not touch
    the gel but lies ``-squeeze_mm`` mm from it (at most :data:`NEAR_GAP_MAX_MM`): it dents
    nothing and moves no marker; a sensor profile darkens the view by the object's cover
    (``letac.tactile.render.sensor``), as a real sensor's view darkens under an object just off
    its gel (the authors' 3D-print trials keep 0.9 of their view's change to the last frame,
    0.9-1.6 mm of opening past the slip, with the imprint itself gone).
    """

    surface: SurfaceSpec
    gel_depth_mm: float
    squeeze_mm: float
    conformity: float
    center_mm: tuple[float, float] = (0.0, 0.0)
    shear_mm: tuple[float, float] = (0.0, 0.0)
    stick_ratio: float = 1.0
    slip_mm: tuple[float, float] = (0.0, 0.0)
    normal_force_n: float = 0.0
    shear_force_n: tuple[float, float] = (0.0, 0.0)
    gel_dome_radius_mm: float = math.inf
    twist_rad: float = 0.0
    compliance: ContactCompliance | None = None
    contact_modulus_mpa: float = 0.0


@dataclass(frozen=True, slots=True, eq=False)
class TactileTruth:
    """Simulator ground truth that comes with a rendered frame.

    ``contact_mask`` (H, W) bool; ``depth_mm`` (H, W) float32 gel indentation (positive into
    the gel); marker arrays are (K, 2) float32 pixel positions (x, y) of marker centres in the
    no-contact reference frame and in this frame; ``marker_visible`` (K,) bool says whether a
    marker is inside the image.
    """

    contact_mask: NDArray[np.bool_]
    depth_mm: NDArray[np.float32]
    marker_ref_px: NDArray[np.float32]
    marker_px: NDArray[np.float32]
    marker_visible: NDArray[np.bool_]
    normal_force_n: float = 0.0
    shear_force_n: tuple[float, float] = (0.0, 0.0)

    @property
    def marker_disp_px(self) -> NDArray[np.float32]:
        """Marker displacement vectors (K, 2) in pixels."""
        return self.marker_px - self.marker_ref_px


@dataclass(frozen=True, slots=True, eq=False)
class TactileFrame:
    """One tactile camera image (uint8 RGB, H x W x 3) with its capture time and sequence number."""

    image: NDArray[np.uint8]
    time_s: float
    seq: int
    truth: TactileTruth | None = None


@dataclass(frozen=True, slots=True)
class TactileFeatures:
    """Low-dimensional tactile signals the model-based controllers use (paper Sec. IV).

    ``contact_area_px`` is c, pixels of the contact mask; ``marker_signal_px`` is d, the length
    of the sum of marker displacement vectors. ``valid`` is False when the frame could not be
    used (tracking lost, bad image); ``reason`` says why. Consumers must not use c or d of an
    invalid sample.
    """

    contact_area_px: float
    marker_signal_px: float
    valid: bool = True
    reason: str = ""
    latency_ms: float = 0.0


@dataclass(frozen=True, slots=True, eq=False)
class Observation:
    """What a controller sees at one tick: time, gripper state, the latest frame and its features.

    ``frame`` or ``features`` may be ``None`` when no (fresh) data is available; controllers must
    then hold or fall back safely.

    ``frame_first_seen_s`` is the frame's freshness, decided once per tick by its one owner, the
    control loop (:func:`letac.runtime.loop.run_episode`): the loop time (s) at which the loop first
    saw this frame's ``seq``. It equals ``time_s`` on the tick a new frame arrives and stays the same
    while the sensor repeats that frame (the watchdog holds on a frame repeated longer than it
    allows; a controller reuses what it computed from that frame). None where the caller does not
    track it: every frame then counts as new, and a repeated frame is not noticed.
    """

    time_s: float
    gripper: GripperState
    frame: TactileFrame | None = None
    features: TactileFeatures | None = None
    extras: dict[str, float] = field(default_factory=dict)
    frame_first_seen_s: float | None = None


@dataclass(frozen=True, slots=True)
class PlannedTrajectory:
    """What an MPC planned at one tick over its horizon (the thing only an MPC can show).

    ``widths_mm`` and ``speeds_mm_s`` are the predicted finger-pad width and speed at steps
    k = 1..N after the tick, ``dt_s`` apart (so step k lies ``k * dt_s`` seconds ahead);
    ``accels_mm_s2`` the planned accelerations a_0..a_{N-1}. ``status`` is the QP's status
    ("optimal", or the failure, then the arrays may be empty); ``active_bounds`` names the box
    limits the plan touches ("width_min", "width_max", "speed_min", "speed_max", "accel_min",
    "accel_max"), so a user sees at a glance whether the solver was pinned against a limit.
    """

    dt_s: float
    widths_mm: tuple[float, ...]
    speeds_mm_s: tuple[float, ...]
    accels_mm_s2: tuple[float, ...]
    status: str = "optimal"
    active_bounds: tuple[str, ...] = ()


def near_patch(
    surface: SurfaceSpec,
    gap_mm: float,
    *,
    center_mm: tuple[float, float],
    slip_mm: tuple[float, float],
    gel_dome_radius_mm: float,
) -> ContactPatch | None:
    """The near :class:`ContactPatch` of an object ``gap_mm`` off the gel (<= 0: just touching,
    taken as 0): no dent, no force, ``squeeze_mm`` = -gap; None beyond :data:`NEAR_GAP_MAX_MM`."""
    if gap_mm > NEAR_GAP_MAX_MM:
        return None
    return ContactPatch(
        surface=surface,
        gel_depth_mm=0.0,
        squeeze_mm=-max(gap_mm, 0.0),
        conformity=0.0,
        center_mm=center_mm,
        slip_mm=slip_mm,
        gel_dome_radius_mm=gel_dome_radius_mm,
    )
