"""Configuration of automated data collection (paper Sec. III-D), loadable from TOML.

Every number of the paper's protocol is a field with the paper's value as default; domain
randomisation ranges (sensor optics, block properties) are ``(low, high)`` pairs drawn uniformly
per trial (block) or per sensor variant (optics). Load a file with :func:`load_collection_config`.

Symbols (paper -> code -> unit):
    dx, dy      -> max_offset_x_mm, max_offset_y_mm       -> mm (|dx| < 35, |dy| < 21)
    4.5 mm/s    -> open_speed_mm_s                         -> mm/s
    60 Hz       -> frame_rate_hz                           -> Hz
    5 mm/s      -> slip_speed_mm_s                         -> mm/s (follower speed = slip)
    T_rec       -> recorded_frames                         -> frames kept per trial (None: all)
    0.2 s       -> post_slip_s                             -> s
    K           -> impedance_stiffness_n_per_mm            -> N/mm (load = K * offset, 0-12 N)
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Literal, TypeVar

from letac.config import from_mapping, load_toml, require
from letac.datasets.labels import EmptyFrameRule
from letac.physics.contact import FINGER_COMPLIANCE_MM_PER_N
from letac.physics.objects import TRAINING_BLOCKS
from letac.tactile.contact import VISIBLE_CONTACT_FRACTION

__all__ = [
    "AUTHORS_PROTOCOL",
    "AUTHORS_RIG",
    "DEFAULT_TRAINING_BLOCKS",
    "MAX_ROLLING_MM_PER_N",
    "BlockRandomisation",
    "CollectionConfig",
    "ProtocolConfig",
    "ProtocolOverride",
    "RigConfig",
    "RigOverride",
    "SensorRandomisation",
    "load_collection_config",
]

Range = tuple[float, float]

DEFAULT_TRAINING_BLOCKS: tuple[str, ...] = TRAINING_BLOCKS
"""Catalogue names of the paper's four training blocks (rigid 3D print, hard rubber, soft rubber,
XP-565 gel), from ``letac.physics.objects.TRAINING_BLOCKS``."""


def _check_range(name: str, r: Range, lo: float = -math.inf, hi: float = math.inf) -> None:
    require(
        len(r) == 2 and math.isfinite(r[0]) and math.isfinite(r[1]) and lo <= r[0] <= r[1] <= hi,
        f"{name} must be (low, high) with {lo} <= low <= high <= {hi}, got {r}",
    )


_C = TypeVar("_C", "ProtocolConfig", "RigConfig")


def _with_override(config: _C, override: ProtocolOverride | RigOverride | None) -> _C:
    """``config`` with the set (not None) fields of a per-object ``override`` replaced and no
    per-object table left (itself without an override)."""
    if override is None:
        return config
    changes = {
        f.name: getattr(override, f.name)
        for f in dataclasses.fields(override)
        if getattr(override, f.name) is not None
    }
    return dataclasses.replace(config, per_object={}, **changes)


def _check_per_object_fields(fields: ProtocolOverride | ProtocolConfig) -> None:
    """The bounds of the fields a block may override (its recording window and load draw), for
    the protocol and its per-object overrides alike (None: not set there)."""
    if fields.no_load_fraction is not None:
        require(0.0 <= fields.no_load_fraction <= 1.0, "no_load_fraction must be in [0, 1]")
    for name in ("max_offset_x_mm", "max_offset_y_mm"):
        value = getattr(fields, name)
        require(value is None or value >= 0.0, f"{name} must be >= 0 mm")
    if fields.start_margin_mm is not None:
        _check_range("start_margin_mm", fields.start_margin_mm, 0.0, 20.0)
    if fields.start_width_mm is not None:
        require(
            math.isfinite(fields.start_width_mm) and 0.0 < fields.start_width_mm <= 110.0,
            f"start_width_mm must be in (0, 110] mm (the gripper's stroke), got {fields.start_width_mm}",
        )
    if fields.still_frames is not None:
        require(0 <= fields.still_frames <= 600, "still_frames must be in [0, 600]")
    if fields.recorded_frames is not None:
        require(1 <= fields.recorded_frames <= 100_000, "recorded_frames must be in [1, 100000]")


@dataclass(frozen=True)
class ProtocolOverride:
    """Per-object changes to the trial protocol (None keeps the protocol's value).

    The authors' rig starts each block at its own width and keeps a fixed number of frames per
    block, so how far before slip a recording starts and how many frames it keeps differ by block
    (measured on ``letac-real-dev`` by ``letac sensor compare``; see docs/sensor.md). The leader
    offsets' box and the share of trials without a load also differ by block there.
    """

    start_margin_mm: Range | None = None
    start_width_mm: float | None = None
    still_frames: int | None = None
    recorded_frames: int | None = None
    max_offset_x_mm: float | None = None
    max_offset_y_mm: float | None = None
    no_load_fraction: float | None = None

    def __post_init__(self) -> None:
        _check_per_object_fields(self)


@dataclass(frozen=True)
class ProtocolConfig:
    """The trial protocol of the paper (defaults are its numbers; see the module symbol table).

    ``impedance_stiffness_n_per_mm`` maps the leader offsets to the horizontal load (the paper:
    0-12 N over the offset range, so 12 N / |(35, 21)| mm = 0.294 N/mm). ``grasp_force_n`` is the
    range of the follower's initial tight grasp; ``settle_s`` the time allowed for the load to
    build up before the gripper opens; ``max_open_s`` ends a trial that never slips.
    ``empty_trial_fraction`` adds that many no-contact trials (relative to the contact trials)
    of ``empty_frames`` frames each, labelled by ``empty``.
    ``start_margin_mm`` (None: off) replaces the drawn ``grasp_force_n`` by the force that puts
    the follower that many mm (drawn uniformly) before the width where its grip would just carry
    the load, and ``still_frames`` frames are recorded before the gripper starts to open: the
    authors' recordings start 0.3-1.35 mm before slip (10th-90th percentile over the four blocks
    of ``letac-real-dev``, median 0.82) with 5-8 still frames (median 6); the recorded slip
    comes a little past the width the margin is drawn from (the slip is seen by the follower's
    speed) and the gripper moves a frame after its command, so ``AUTHORS_PROTOCOL`` draws
    margins less that overshoot and commands one still frame fewer (``letac sensor compare``
    measures both as recorded).
    ``start_width_mm`` (None: off; takes precedence over ``start_margin_mm``) starts every
    trial at that gripper width instead, whatever its load, as the authors' rig does: every
    trial of a block in ``letac-real-dev`` starts at one width (3D print 17.70 mm, hard rubber
    7.60, gel 8.70, soft rubber 16.40 loaded and 16.70 in its unloaded session), so how far
    before slip it starts follows the load (a heavier load slips at a narrower width, closer to
    the start). A margin drawn independently of the load spreads a collection's start widths by
    0.8-1.5 mm (10th-90th percentile) and ties them to the load (correlation -0.76 to -0.89), a
    cue the real recordings do not hold. The follower's force there is the rig's
    (``CollectionRig.grasp_force_for_width``).
    ``recorded_frames`` (None: every frame to the end of the post-slip window) keeps only the
    first that many frames of a trial, as the authors' recordings do (20 frames, 30 for the 3D
    print, whether or not the block has slipped by then); the trial still runs until slip, so
    its label is the slip width either way. ``no_load_fraction`` of the contact trials move the
    leader by nothing: the block is gripped and released without an external load, as the
    authors also recorded (paper Sec. III-D: "some raw tactile images when not applying external
    force"; 16-37 % of each block's trials in ``letac-real-dev``); such a trial never slips and
    is labelled by the per-material fit on the load, like the authors' (its start margin is drawn
    against the load of the offsets it would have had, so its start width is distributed as the
    loaded trials', as the authors' rig starts every trial of a block at one width). The
    choice is drawn after the offsets and the grip, so those draws do not depend on it.
    ``stratified`` (a simulated collection's choice) spreads each object's offsets and no-load
    trials evenly over its trials by their index (``letac.collect.protocol.stratified_draws``)
    instead of drawing them independently, so the collection holds the protocol's share and
    spread of loads closely. ``per_object`` overrides the margin, still frames, recorded frames,
    offset box and no-load share for named objects (:class:`ProtocolOverride`; :meth:`for_object`).
    ``visible_contact_dn`` > 0 marks a frame ``in_contact`` only when the camera shows the
    contact: more than ``visible_contact_fraction`` of the 4x area-reduced frame differs from the
    sensor's no-contact frame by over ``visible_contact_dn`` grey levels
    (:func:`letac.tactile.contact.contact_visible_fraction`). A soft object can touch without a
    visible imprint; taught as contact, such frames carry opening labels on images that look
    empty. 0 (the default, as the shipped letac-sim-blocks data was collected) keeps the
    physical flag.
    """

    max_offset_x_mm: float = 35.0
    max_offset_y_mm: float = 21.0
    impedance_stiffness_n_per_mm: float = 12.0 / math.hypot(35.0, 21.0)
    open_speed_mm_s: float = 4.5
    frame_rate_hz: float = 60.0
    slip_speed_mm_s: float = 5.0
    post_slip_s: float = 0.2
    grasp_force_n: Range = (12.0, 20.0)
    settle_s: float = 0.3
    max_open_s: float = 4.0
    contact_velocity_max_mm_s: float = 1.0
    visible_contact_dn: float = 0.0
    visible_contact_fraction: float = VISIBLE_CONTACT_FRACTION
    empty_trial_fraction: float = 0.2
    empty_frames: int = 10
    start_margin_mm: Range | None = None
    start_width_mm: float | None = None
    still_frames: int = 0
    recorded_frames: int | None = None
    no_load_fraction: float = 0.0
    stratified: bool = False
    per_object: dict[str, ProtocolOverride] = field(default_factory=dict)
    empty: EmptyFrameRule = field(default_factory=EmptyFrameRule)

    def __post_init__(self) -> None:
        require(self.impedance_stiffness_n_per_mm > 0, "impedance_stiffness_n_per_mm must be > 0")
        require(self.open_speed_mm_s > 0, "open_speed_mm_s must be > 0")
        require(0 < self.frame_rate_hz <= 1000, "frame_rate_hz must be in (0, 1000]")
        require(self.slip_speed_mm_s > 0, "slip_speed_mm_s must be > 0")
        require(self.post_slip_s >= 0, "post_slip_s must be >= 0")
        _check_range("grasp_force_n", self.grasp_force_n, 0.0)
        require(self.settle_s >= 0 and self.max_open_s > 0, "settle_s >= 0 and max_open_s > 0 required")
        require(self.contact_velocity_max_mm_s >= 0, "contact_velocity_max_mm_s must be >= 0")
        require(self.visible_contact_dn >= 0, "visible_contact_dn must be >= 0 (0: off)")
        require(0 <= self.visible_contact_fraction < 1, "visible_contact_fraction must be in [0, 1)")
        require(self.empty_trial_fraction >= 0, "empty_trial_fraction must be >= 0")
        require(self.empty_frames >= 1, "empty_frames must be >= 1")
        _check_per_object_fields(self)

    def for_object(self, name: str) -> ProtocolConfig:
        """This protocol with the overrides of ``per_object[name]`` applied (itself if none)."""
        return _with_override(self, self.per_object.get(name))


@dataclass(frozen=True)
class SensorRandomisation:
    """Ranges of the GelSight optics randomised per sensor variant.

    ``variants`` distinct sensors are drawn from the master seed; each trial uses one of them
    (building a renderer costs ~50-100 ms, a trial ~50 ms of rendering, so sensors are shared by
    trials rather than rebuilt per trial). Gains multiply the renderer's defaults; the background
    colour moves by up to ``background_rgb_jitter`` per channel; marker grid offsets are in px.
    ``include_nominal`` makes variant 0 the nominal sensor (the renderer's defaults, which the
    simulated experiments grasp with), as the paper collects its data with the GelSight it then
    grasps with; the other variants stay randomised around it.
    """

    variants: int = 8
    include_nominal: bool = False
    light_gain: Range = (0.85, 1.15)
    light_rotation_deg: Range = (-6.0, 6.0)
    background_gain: Range = (0.92, 1.08)
    background_rgb_jitter: float = 8.0
    marker_offset_px: Range = (-4.0, 4.0)
    noise_std: Range = (1.0, 3.0)

    def __post_init__(self) -> None:
        require(self.variants >= 1, "variants must be >= 1")
        _check_range("light_gain", self.light_gain, 0.0)
        _check_range("light_rotation_deg", self.light_rotation_deg, -180.0, 180.0)
        _check_range("background_gain", self.background_gain, 0.0)
        require(self.background_rgb_jitter >= 0, "background_rgb_jitter must be >= 0")
        _check_range("marker_offset_px", self.marker_offset_px)
        _check_range("noise_std", self.noise_std, 0.0)


@dataclass(frozen=True)
class BlockRandomisation:
    """Ranges of the block properties randomised per trial (multipliers on the catalogue values)."""

    friction_scale: Range = (0.9, 1.1)
    modulus_scale: Range = (0.8, 1.25)
    mass_scale: Range = (0.9, 1.1)

    def __post_init__(self) -> None:
        _check_range("friction_scale", self.friction_scale, 0.0)
        _check_range("modulus_scale", self.modulus_scale, 0.0)
        _check_range("mass_scale", self.mass_scale, 0.0)


#: Largest rolling compliance of the rig, mm/N (``RigConfig`` and ``RigOverride``; the rig fit
#: clamps its rounds to it).
MAX_ROLLING_MM_PER_N = 20.0


def _check_placement_fields(fields: RigOverride | RigConfig) -> None:
    """The bounds of the placement a block may override (its contact centre range and rolling
    compliance), for the rig and its per-object overrides alike (None: not set there)."""
    for name in ("contact_centre_x_mm", "contact_centre_y_mm"):
        value = getattr(fields, name)
        if value is not None:
            _check_range(name, value)
    rolling = fields.rolling_compliance_mm_per_n
    if rolling is not None:
        require(
            len(rolling) == 2 and all(math.isfinite(c) and 0.0 <= c <= MAX_ROLLING_MM_PER_N for c in rolling),
            f"rolling_compliance_mm_per_n must be two values in [0, {MAX_ROLLING_MM_PER_N:g}] mm/N, "
            f"got {rolling}",
        )


@dataclass(frozen=True)
class RigOverride:
    """Per-object placement of the block on the pad (None keeps the rig's value): where each
    block's face lands and how far it rolls under the load differ by block in the authors'
    recordings (``letac sensor compare``'s ``imprint_rest_{x,y}_px`` and
    ``imprint_travel_{x,y}_px_per_mm``; ``letac sensor fit-rig`` fits them)."""

    contact_centre_x_mm: Range | None = None
    contact_centre_y_mm: Range | None = None
    rolling_compliance_mm_per_n: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        _check_placement_fields(self)


@dataclass(frozen=True)
class RigConfig:
    """The simulated dual-arm rig (values are estimates).

    ``backend``: "dual_arm" (:mod:`letac.collect.sim_rig`: gripper dynamics + contact law +
    impedance follower, with the fingers' structural compliance ``finger_compliance_mm_per_n``
    in series) or "world" (:mod:`letac.collect.world_rig`: the same protocol on the physics
    helper's ``GraspWorld`` with the same finger compliance).
    ``contact_centre_x_mm``/``contact_centre_y_mm``: where the block's face centre lands on the
    pad, drawn per trial (``per_object``: per block, see :class:`RigOverride`).
    ``rolling_compliance_mm_per_n`` (x, y along the pad image's axes): how far the contact point
    moves on the pad per N of the external load along that axis, the block rolling on the domed
    gel as the load tilts it in the grasp (the dual-arm backend only). ``pad_rotation_deg``: how
    the sensor is mounted, the turn from the leader's offset axes to the pad image's axes (the
    load along the offset (dx, dy) shows in the image along that offset turned by it). The
    impedance stiffness is the protocol's.
    """

    backend: Literal["dual_arm", "world"] = "dual_arm"
    follower_mass_kg: float = 2.0
    damping_ratio: float = 0.7
    finger_compliance_mm_per_n: float = FINGER_COMPLIANCE_MM_PER_N
    contact_centre_x_mm: Range = (-1.5, 1.5)
    contact_centre_y_mm: Range = (-1.5, 1.5)
    pad_rotation_deg: float = 0.0
    rolling_compliance_mm_per_n: tuple[float, float] = (0.0, 0.0)
    per_object: dict[str, RigOverride] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require(
            self.backend in ("dual_arm", "world"),
            f"rig.backend must be dual_arm or world, got {self.backend!r}",
        )
        _check_placement_fields(self)
        rolls = any(self.rolling_compliance_mm_per_n) or any(
            o.rolling_compliance_mm_per_n is not None and any(o.rolling_compliance_mm_per_n)
            for o in self.per_object.values()
        )
        require(
            self.backend == "dual_arm" or not rolls,
            "rig.rolling_compliance_mm_per_n is modelled by the dual_arm backend only; set it to "
            "[0.0, 0.0] (also per object) for the world backend",
        )
        require(self.follower_mass_kg > 0 and self.damping_ratio >= 0, "follower mass > 0, damping >= 0")
        require(self.finger_compliance_mm_per_n >= 0, "finger_compliance_mm_per_n must be >= 0")
        require(
            math.isfinite(self.pad_rotation_deg) and -360.0 <= self.pad_rotation_deg <= 360.0,
            f"rig.pad_rotation_deg must be in [-360, 360], got {self.pad_rotation_deg}",
        )

    def for_object(self, name: str) -> RigConfig:
        """This rig with the placement of ``per_object[name]`` applied (itself if none)."""
        return _with_override(self, self.per_object.get(name))


@dataclass(frozen=True)
class CollectionConfig:
    """A whole collection run: which objects, how many trials, frame size, protocol, randomisation.

    ``trials_per_object`` contact trials per object (plus the protocol's no-contact trials);
    ``seed`` is the master seed (trial seeds derive from it, object name and trial number);
    ``store_truth`` keeps the simulator's physical ground truth per frame (forces, slide, stick
    state); ``image_truth`` also renders image truth to record the true contact area and marker
    signal per frame (slower: ~30 % more render time); ``objects_file`` adds objects from a user TOML
    (``letac.physics.objects.load_objects_toml`` schema) to the shipped catalogue.
    ``sensor_profile`` renders on a real sensor's profile (``letac sensor calibrate``; "default"
    is the shipped one, the authors' sensor): its frame size replaces ``frame_height_px`` x
    ``frame_width_px``, each trial draws one of its no-contact recordings, and the sensor
    variants randomise the lighting of the contact signal around it.
    """

    objects: tuple[str, ...] = DEFAULT_TRAINING_BLOCKS
    trials_per_object: int = 20
    seed: int = 0
    frame_height_px: int = 240
    frame_width_px: int = 320
    store_truth: bool = True
    image_truth: bool = False
    objects_file: str | None = None
    sensor_profile: str | None = None
    rig: RigConfig = field(default_factory=RigConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    sensor: SensorRandomisation = field(default_factory=SensorRandomisation)
    block: BlockRandomisation = field(default_factory=BlockRandomisation)

    def __post_init__(self) -> None:
        require(len(self.objects) >= 1, "objects must name at least one catalogue object")
        require(len(set(self.objects)) == len(self.objects), "objects must not repeat")
        require(
            all(o and o != "empty" for o in self.objects), "object names must be non-empty and not 'empty'"
        )
        require(self.trials_per_object >= 1, "trials_per_object must be >= 1")
        for table, names in (("protocol", self.protocol.per_object), ("rig", self.rig.per_object)):
            unknown = sorted(set(names) - set(self.objects))
            require(
                not unknown,
                f"{table}.per_object names {', '.join(unknown)}, not among the collected objects "
                f"({', '.join(self.objects)}); fix the table name or add the object",
            )
        require(
            16 <= self.frame_height_px <= 2048 and 16 <= self.frame_width_px <= 2048, "frame size 16..2048 px"
        )

    @property
    def n_empty_trials(self) -> int:
        """Number of no-contact trials: round(fraction x all contact trials)."""
        return round(self.protocol.empty_trial_fraction * self.trials_per_object * len(self.objects))


#: The authors' recording protocol as their recordings show it, measured on ``letac-real-dev``
#: (labelled trials; docs/sensor.md). Their rig starts each block at one width, so the margin
#: before slip follows the block's spread of slip widths: we draw it uniformly between the real
#: 10th percentile and the value that keeps the real median (p10, 2 p50 - p10), per block
#: (3D print 0.37 / 0.83, hard rubber 0.53 / 0.83, soft rubber 0.22 / 0.49, gel 0.60 / 1.28 mm),
#: less the simulated slip's overshoot: the slip width a simulated trial records (the follower's
#: speed past ``slip_speed_mm_s``) lies beyond the width where the grip just carries the load by
#: 0.26 mm on the print, 0.11 on either rubber and 0.15 on the gel (``letac sensor compare``'s
#: ``squeeze_margin_mm`` on collections drawn at the real ranges, seed 0: 0.30 / 0.22, 0.15 /
#: 0.07, 0.11 / 0.11 and 0.15 / 0.15 mm, nominal / training collection), so the recorded
#: margins have the real medians. 5 still frames commanded (6 for the gel): the gripper moves a
#: frame after its command, so the recordings show 6 (the gel 7), the real medians (range 5-8);
#: then 20 recorded frames (30 for the 3D print) whether or not the block has slipped by then.
#: The leader offsets of the recordings (their folder names) are not the paper's |dx| < 35,
#: |dy| < 21 mm box: they fill |dx| < 3.2 mm (soft rubber 5.1, gel 3.6) and |dy| < 11 mm (the
#: box of a uniform draw of their standard deviation, sqrt(3) sd), and 28 / 16 / 29 / 37 % of
#: the print's, hard rubber's, soft rubber's and gel's trials have no offset at all (``letac
#: sensor compare``'s ``no_load_fraction``). The impedance stiffness is not given in the paper;
#: 0.44 N/mm is the one at which the simulated slip width falls with the offset as steeply as the
#: recorded one (real over simulated slope of p_slip on |d|, geometric mean over the four
#: blocks: 1.03; 0.294 N/mm, the paper's 12 N over its box, gives 1.38). It puts the largest
#: load at about 5 N rather than the paper's 12 N: either the paper's figure or our catalogued
#: friction and contact compliance is off by that factor, and the recordings cannot tell which
#: (docs/sensor.md).
AUTHORS_PROTOCOL = ProtocolConfig(
    start_margin_mm=(0.3, 1.35),
    still_frames=5,
    recorded_frames=20,
    max_offset_x_mm=3.2,
    max_offset_y_mm=11.0,
    impedance_stiffness_n_per_mm=0.44,
    stratified=True,
    per_object={
        "rigid_block": ProtocolOverride(
            start_margin_mm=(0.11, 1.03), recorded_frames=30, no_load_fraction=0.28
        ),
        "hard_rubber": ProtocolOverride(start_margin_mm=(0.42, 1.02), no_load_fraction=0.16),
        "soft_rubber": ProtocolOverride(
            start_margin_mm=(0.11, 0.65), max_offset_x_mm=5.1, no_load_fraction=0.29
        ),
        "gel_block": ProtocolOverride(
            start_margin_mm=(0.45, 1.81),
            still_frames=6,
            max_offset_x_mm=3.6,
            no_load_fraction=0.37,
        ),
    },
)
#: Where the block's face lands on the pad in the authors' recordings, and how it rolls under
#: the load: fitted by ``letac sensor fit-rig`` (:mod:`letac.collect.rig_fit`) on
#: ``letac-real-dev`` with the shipped sensor profile (docs/sensor.md), 3 rounds of 60 trials
#: per block measured against 60 real ones. Each block's contact centre is where its simulated
#: footprint (the still views' mean contact signal, whatever its colour) lies on the authors'
#: to within about 1 px; the imprints' disc centroids used before followed one bright edge of
#: the faint soft-block imprints, and placed by them the gel block sat 1.1 mm too far right and
#: 1.1 mm too low, the soft rubber 1.2 mm too far right. The spread from trial to trial is
#: about 0.6 x 0.8 mm (the +-1.0 x +-1.4 mm boxes); under the load the discs travel 3-6 px per
#: mm of the leader's offset along x and 1-3 along y, which a rolling compliance of 0.45-0.6
#: mm/N along x and up to 0.4 along y gives. Their markers move against the leader's offsets
#: (over 160 trials of letac-real-dev, the image displacement's correlation with the offset is
#: -0.90 along x and -0.92 along y): a half turn.
AUTHORS_RIG = RigConfig(
    contact_centre_x_mm=(-1.0, 1.0),
    contact_centre_y_mm=(-1.4, 1.4),
    pad_rotation_deg=180.0,
    per_object={
        "rigid_block": RigOverride(
            contact_centre_x_mm=(-2.01, -0.01),
            contact_centre_y_mm=(-2.04, 0.76),
            rolling_compliance_mm_per_n=(0.54, 0.38),
        ),
        "hard_rubber": RigOverride(
            contact_centre_x_mm=(-1.41, 0.59),
            contact_centre_y_mm=(-2.10, 0.70),
            rolling_compliance_mm_per_n=(0.46, 0.22),
        ),
        "soft_rubber": RigOverride(
            contact_centre_x_mm=(-1.62, 0.38),
            contact_centre_y_mm=(-2.03, 0.77),
            rolling_compliance_mm_per_n=(0.48, 0.40),
        ),
        "gel_block": RigOverride(
            contact_centre_x_mm=(-0.65, 1.35),
            contact_centre_y_mm=(-3.11, -0.31),
            rolling_compliance_mm_per_n=(0.61, 0.02),
        ),
    },
)


def load_collection_config(path: str | os.PathLike[str]) -> CollectionConfig:
    """Read a :class:`CollectionConfig` from TOML (unknown keys are errors)."""
    return from_mapping(CollectionConfig, load_toml(path), where=str(path))
