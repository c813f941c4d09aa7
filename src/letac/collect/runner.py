"""Collect a simulated data set: plan trials, run them (serially, on a process pool, or on Ray),
write each one atomically into a letac zarr store, resume after a crash.

Reproducibility: trial ``(object, n)`` draws everything from ``SeedSequence([seed, crc32(object),
n])`` (physics, offsets, block properties, sensor variant; a spawned child for the labels'
random velocities), so a trial's content depends only on the config and its id - not on the
order trials run in, on the worker that ran it, or on which trials were already on disk. A
serial run, a pool run and a killed-and-resumed run therefore write identical trials (equal
digests). Sensor optics come in ``sensor.variants`` variants drawn from
``SeedSequence([seed, crc32("sensor"), v])``; each process keeps the renderers it has built, and
the pool receives the trials in batches grouped by sensor variant, so a worker builds each
renderer it needs about once (a build costs ~0.08-0.15 s of CPU, a trial's rendering ~0.1 s).
A pool run killed mid-way loses at most the trial in flight in each worker.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
import zlib
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from letac.collect.config import CollectionConfig, ProtocolConfig
from letac.collect.protocol import TrialRecording, run_empty_trial, run_release_trial, stratified_draws
from letac.collect.sim_rig import DualArmSimRig, FollowerArm
from letac.collect.world_rig import WorldCollectionRig
from letac.config import to_mapping
from letac.datasets.labels import contact_velocities_mm_s, empty_frame_labels
from letac.datasets.store import DatasetWriter, StoredLabelKind, TrialData, code_version, write_trial
from letac.errors import ConfigError, RunInterrupted
from letac.parallel import resolve_workers, run_jobs
from letac.physics.objects import ObjectSpec, load_catalogue, load_objects_toml
from letac.ray_cluster import connect_ray
from letac.tactile.render import RenderConfig, SimulatedGelSight
from letac.tactile.render.profile import BackgroundBank, SensorProfile, shared_profile
from letac.types import TactileFrame

__all__ = [
    "EMPTY_OBJECT",
    "CollectionReport",
    "TrialOutcome",
    "TrialSpec",
    "clear_renderer_cache",
    "collect_dataset",
    "plan_trials",
    "randomised_block",
    "resolve_objects",
    "sensor_config",
    "sensor_variant_of",
    "simulate_trial",
]

EMPTY_OBJECT = "empty"


@dataclass(frozen=True)
class TrialSpec:
    """One unit of work: trial number ``index`` of ``object_name`` ("empty": no contact)."""

    object_name: str
    index: int

    @property
    def trial_id(self) -> str:
        """``"<object>-<index:05d>"``."""
        return f"{self.object_name}-{self.index:05d}"


@dataclass(frozen=True)
class TrialOutcome:
    """What a worker reports back after writing a trial (``cpu_s``: its process CPU time for it)."""

    trial_id: str
    n_frames: int
    label_kind: str
    digest: str
    cpu_s: float = 0.0


@dataclass(frozen=True)
class CollectionReport:
    """Summary of one ``collect_dataset`` call (``frames_per_s`` over this call's trials).

    ``cpu_s`` sums the CPU time the trials took in their processes (simulation, rendering,
    compression, writing; not pool start-up), so ``frames_per_cpu_s`` says what one free core
    achieves, independent of other load on the machine.
    """

    out: str
    trials_planned: int
    trials_written: int
    trials_skipped: int
    frames_written: int
    elapsed_s: float
    workers: int
    cpu_s: float = 0.0

    @property
    def frames_per_s(self) -> float:
        """Frames written per second of wall time."""
        return self.frames_written / self.elapsed_s if self.elapsed_s > 0 else math.nan

    @property
    def frames_per_cpu_s(self) -> float:
        """Frames written per second of CPU time spent on the trials."""
        return self.frames_written / self.cpu_s if self.cpu_s > 0 else math.nan


def plan_trials(config: CollectionConfig) -> list[TrialSpec]:
    """Every trial of the run: ``trials_per_object`` per object, then the no-contact trials."""
    specs = [TrialSpec(o, i) for o in config.objects for i in range(config.trials_per_object)]
    specs.extend(TrialSpec(EMPTY_OBJECT, i) for i in range(config.n_empty_trials))
    return specs


def _seed_words(seed: int, name: str, index: int) -> list[int]:
    return [int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode("utf-8")), int(index)]


@lru_cache(maxsize=4)
def _objects(objects_file: str | None) -> dict[str, ObjectSpec]:
    objects = dict(load_catalogue())
    if objects_file is not None:
        objects.update(load_objects_toml(objects_file))
    return objects


def resolve_objects(config: CollectionConfig) -> dict[str, ObjectSpec]:
    """The config's objects from the catalogue (+ ``objects_file``); unknown names are an error."""
    known = _objects(config.objects_file)
    missing = [o for o in config.objects if o not in known]
    if missing:
        raise ConfigError(f"unknown object {missing[0]!r}; catalogue objects are: {', '.join(sorted(known))}")
    return {o: known[o] for o in config.objects}


def sensor_config(config: CollectionConfig, variant: int) -> RenderConfig:
    """Render config of sensor variant ``variant`` (optics drawn from the sensor ranges)."""
    s = config.sensor
    rng = np.random.default_rng(_seed_words(config.seed, "sensor", variant))
    base = RenderConfig()
    profile = _profile(config.sensor_profile)
    h, w = (
        (profile[0].height_px, profile[0].width_px)
        if profile
        else (config.frame_height_px, config.frame_width_px)
    )
    field_h_mm, field_w_mm = base.field_mm
    sized = dataclasses.replace(
        base,
        height_px=h,
        width_px=w,
        mm_per_px=field_w_mm / w,
        mm_per_px_y=None if math.isclose(field_h_mm / h, field_w_mm / w) else field_h_mm / h,
    )
    if s.include_nominal and variant == 0:
        return sized  # the nominal sensor, at the collection's frame size
    bg = tuple(
        float(np.clip(c + rng.uniform(-s.background_rgb_jitter, s.background_rgb_jitter), 0, 255))
        for c in base.background_rgb
    )
    return dataclasses.replace(
        sized,
        light_gain=float(rng.uniform(*s.light_gain)),
        light_rotation_deg=float(rng.uniform(*s.light_rotation_deg)),
        background_gain=float(rng.uniform(*s.background_gain)),
        background_rgb=(bg[0], bg[1], bg[2]),
        marker_offset_px=(float(rng.uniform(*s.marker_offset_px)), float(rng.uniform(*s.marker_offset_px))),
        noise_std=float(rng.uniform(*s.noise_std)),
        noise_seed=int(rng.integers(2**31)),
        marker_seed=int(rng.integers(2**31)),
    )


#: This process's sensors, per sensor variant's optics and profile: built once (the tables, the
#: profile's clean reference and warp grids), shared by the trials of that variant.
_SENSORS: OrderedDict[tuple[RenderConfig, str | None], SimulatedGelSight] = OrderedDict()


def clear_renderer_cache() -> None:
    """Forget this process's sensors and their renderers (the next trial builds them afresh, as
    in a new process; ``letac bench collect`` starts every timed run cold with it)."""
    _SENSORS.clear()


def _profile(name: str | None) -> tuple[SensorProfile, BackgroundBank] | None:
    """The sensor profile a collection names (None: the synthetic sensor)."""
    return None if name is None else shared_profile(name)


def trial_sensor(config: CollectionConfig, variant: int, recording: int) -> SimulatedGelSight:
    """The simulated sensor of a trial: variant ``variant``'s optics, on the profile's
    no-contact recording ``recording`` when the collection names a profile."""
    profile = _profile(config.sensor_profile)
    key = (sensor_config(config, variant), config.sensor_profile)
    sensor = _SENSORS.get(key)
    if sensor is None:
        sensor = SimulatedGelSight(key[0], profile)
        _SENSORS[key] = sensor
        if len(_SENSORS) > 16:
            _SENSORS.popitem(last=False)
    return sensor if profile is None else sensor.with_recording(recording)


def randomised_block(obj: ObjectSpec, config: CollectionConfig, rng: np.random.Generator) -> ObjectSpec:
    """``obj`` with friction, modulus (and force curve) and mass scaled by factors drawn from ``rng``."""
    b = config.block
    f_mu = float(rng.uniform(*b.friction_scale))
    f_e = float(rng.uniform(*b.modulus_scale))
    f_m = float(rng.uniform(*b.mass_scale))
    return dataclasses.replace(
        obj,
        mu_gel=min(3.0, obj.mu_gel * f_mu),
        mu_dummy=min(3.0, obj.mu_dummy * f_mu),
        elastic_modulus_mpa=obj.elastic_modulus_mpa * f_e,
        curve_force_n=tuple(v * f_e for v in obj.curve_force_n),
        mass_kg=obj.mass_kg * f_m,
    )


class _FrameSource:
    """A TactileSensor rendering a fixed (no) contact: the no-contact trials."""

    def __init__(self, renderer: SimulatedGelSight) -> None:
        self._renderer = renderer
        self._seq = 0

    @property
    def frame_shape(self) -> tuple[int, int]:
        return self._renderer.config.height_px, self._renderer.config.width_px

    def read_frame(self) -> TactileFrame:
        self._seq += 1
        return self._renderer.render(None, seq=self._seq, with_truth=False)


class _StepClock:
    def __init__(self) -> None:
        self.t_s = 0.0

    def now_s(self) -> float:
        return self.t_s

    def sleep_until(self, t_s: float) -> None:
        self.t_s = max(self.t_s, t_s)


def _trial_streams(
    spec: TrialSpec, config: CollectionConfig
) -> tuple[np.random.Generator, np.random.Generator, np.random.SeedSequence, int]:
    """(physics rng, label rng, gripper seed sequence, sensor variant) of a trial."""
    ss = np.random.SeedSequence(_seed_words(config.seed, spec.object_name, spec.index))
    phys_ss, label_ss, grip_ss = ss.spawn(3)
    rng = np.random.default_rng(phys_ss)
    variant = int(rng.integers(config.sensor.variants))
    return rng, np.random.default_rng(label_ss), grip_ss, variant


def sensor_variant_of(spec: TrialSpec, config: CollectionConfig) -> int:
    """Which sensor variant trial ``spec`` uses (its first random draw)."""
    return _trial_streams(spec, config)[3]


def simulate_trial(spec: TrialSpec, config: CollectionConfig) -> TrialData:
    """Run one trial in simulation and return it ready to write (pure: same inputs, same trial)."""
    rng, label_rng, grip_ss, variant = _trial_streams(spec, config)
    # the profile's recording comes from a stream of its own (the other draws stay as they were)
    recording_rng = np.random.default_rng([*_seed_words(config.seed, spec.object_name, spec.index), 1])
    recording = int(recording_rng.integers(1 << 30))
    renderer = trial_sensor(config, variant, recording)
    extra: dict[str, Any] = {
        "seed_words": _seed_words(config.seed, spec.object_name, spec.index),
        "sensor_variant": variant,
    }
    if config.sensor_profile is not None:
        extra["sensor_recording"] = renderer.recording
    reference = renderer.reference_frame().image  # the store keeps it with the trial
    kind: StoredLabelKind
    if spec.object_name == EMPTY_OBJECT:
        rec = run_empty_trial(_FrameSource(renderer), _StepClock(), config.protocol)
        labels, velocities = empty_frame_labels(len(rec.frames), config.protocol.empty, label_rng)
        kind, material, load_r, p_slip = "empty", EMPTY_OBJECT, 0.0, math.nan
        load = np.zeros(len(rec.frames))
    else:
        base = resolve_objects(config)[spec.object_name]
        block = randomised_block(base, config, rng)
        placement = config.rig.for_object(spec.object_name)
        centre = (
            float(rng.uniform(*placement.contact_centre_x_mm)),
            float(rng.uniform(*placement.contact_centre_y_mm)),
        )
        arm = FollowerArm(
            stiffness_n_per_mm=config.protocol.impedance_stiffness_n_per_mm,
            follower_mass_kg=config.rig.follower_mass_kg,
            damping_ratio=config.rig.damping_ratio,
            finger_compliance_mm_per_n=config.rig.finger_compliance_mm_per_n,
        )
        rig: DualArmSimRig | WorldCollectionRig
        if config.rig.backend == "world":
            rig = WorldCollectionRig(
                block,
                renderer,
                arm=arm,
                contact_centre_mm=centre,
                seed=int(grip_ss.generate_state(1)[0]),
                image_truth=config.image_truth,
                pad_rotation_deg=config.rig.pad_rotation_deg,
            )
        else:
            rig = DualArmSimRig(
                block,
                renderer,
                arm=arm,
                contact_centre_mm=centre,
                rng=np.random.default_rng(grip_ss),
                with_truth=config.image_truth,
                pad_rotation_deg=config.rig.pad_rotation_deg,
                rolling_compliance_mm_per_n=placement.rolling_compliance_mm_per_n,
            )
        protocol = config.protocol.for_object(spec.object_name)
        if protocol.stratified:
            offsets, no_load = stratified_draws(protocol, spec.index)
            rec = run_release_trial(rig, protocol, rng, offsets_mm=offsets, no_load=no_load)
        else:
            rec = run_release_trial(rig, protocol, rng)
        if config.protocol.visible_contact_dn > 0.0:
            rec.in_contact = visible_contact_flags(rec, reference, config.protocol)
        n = len(rec.frames)
        velocities = contact_velocities_mm_s(n, config.protocol.contact_velocity_max_mm_s, label_rng)
        kind = "measured" if rec.slipped else "no_slip"
        p_slip = rec.p_slip_mm
        labels = np.full(n, p_slip)
        material, load_r = spec.object_name, math.hypot(rec.offset_x_mm, rec.offset_y_mm)
        load = np.full(n, rec.load_n[0])
        extra.update(
            offset_x_mm=rec.offset_x_mm,
            offset_y_mm=rec.offset_y_mm,
            grasp_force_n=rec.grasp_force_n,
            contact_centre_mm=list(centre),
            slip_index=rec.slip_index,
            slip_width_mm=_none_if_nan(rec.slip_width_mm),
            end_reason=rec.end_reason,
            opening_start_time_s=rec.opening_start_time_s,
            slip_onset_time_s=_none_if_nan(rig.slip_onset_time_s),
            slip_onset_width_mm=_none_if_nan(rig.slip_onset_width_mm),
            block={
                "mu_gel": block.mu_gel,
                "mu_dummy": block.mu_dummy,
                "elastic_modulus_mpa": block.elastic_modulus_mpa,
                "mass_kg": block.mass_kg,
            },
        )
    return _trial_data(
        spec, kind, material, rec, labels, velocities, load, load_r, p_slip, extra, config, reference
    )


def visible_contact_flags(rec: TrialRecording, reference: np.ndarray, protocol: ProtocolConfig) -> list[bool]:
    """``in_contact`` of each frame, kept only where the camera shows the contact (see
    :class:`letac.collect.config.ProtocolConfig`, ``visible_contact_dn``)."""
    from letac.tactile.contact import contact_visible_fraction

    return [
        bool(touching)
        and contact_visible_fraction(frame, reference, protocol.visible_contact_dn)
        > protocol.visible_contact_fraction
        for frame, touching in zip(rec.frames, rec.in_contact, strict=True)
    ]


def _none_if_nan(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


def _trial_data(
    spec: TrialSpec,
    kind: StoredLabelKind,
    material: str,
    rec: TrialRecording,
    labels: np.ndarray,
    velocities: np.ndarray,
    load: np.ndarray,
    load_r: float,
    p_slip: float,
    extra: dict[str, Any],
    config: CollectionConfig,
    reference: np.ndarray,
) -> TrialData:
    truth: dict[str, np.ndarray] = {}
    if config.store_truth:
        truth = {k: np.asarray(v, dtype=np.float64) for k, v in rec.truth.items()}
        truth["measured_load_n"] = np.asarray(rec.load_n, dtype=np.float64)
        truth["follower_speed_reading_mm_s"] = np.asarray(rec.follower_speed_mm_s, dtype=np.float64)
    return TrialData(
        trial_id=spec.trial_id,
        material=material,
        object_name=spec.object_name,
        label_kind=kind,
        frames=np.stack(rec.frames),
        width_mm=np.asarray(rec.width_mm, dtype=np.float64),
        velocity_mm_s=np.asarray(velocities, dtype=np.float64),
        label_mm=np.asarray(labels, dtype=np.float64),
        load_n=np.asarray(load, dtype=np.float64),
        in_contact=np.asarray(rec.in_contact, dtype=bool),
        time_s=np.asarray(rec.time_s, dtype=np.float64),
        load_r_mm=load_r,
        p_slip_mm=p_slip,
        truth=truth,
        extra=extra,
        reference=np.asarray(reference, dtype=np.uint8),
    )


def _collect_one(args: tuple[CollectionConfig, TrialSpec, str]) -> TrialOutcome:
    """Worker entry point: simulate one trial and write it atomically into the store."""
    config, spec, out = args
    cpu0 = time.process_time()
    trial = simulate_trial(spec, config)
    digest = write_trial(out, trial)
    return TrialOutcome(spec.trial_id, trial.n_frames, trial.label_kind, digest, time.process_time() - cpu0)


def _collect_batch(args: tuple[CollectionConfig, tuple[TrialSpec, ...], str]) -> list[TrialOutcome]:
    """Worker entry point for a batch of trials (sharing sensor variants, so renderers are reused)."""
    config, specs, out = args
    return [_collect_one((config, spec, out)) for spec in specs]


def _batches(todo: list[TrialSpec], config: CollectionConfig, n_workers: int) -> list[tuple[TrialSpec, ...]]:
    """Trials grouped by sensor variant, cut into batches (>= 4 per worker where possible)."""
    ordered = sorted(todo, key=lambda s: (sensor_variant_of(s, config), s.object_name, s.index))
    size = max(1, min(16, math.ceil(len(ordered) / (4 * n_workers))))
    return [tuple(ordered[i : i + size]) for i in range(0, len(ordered), size)]


def store_metadata(config: CollectionConfig) -> dict[str, Any]:
    """Metadata saved in the store: resumes must match ``config`` (everything that shapes a trial)."""
    full = to_mapping(config)
    trial_shaping = {k: v for k, v in full.items() if k not in ("objects", "trials_per_object")}
    return {
        "source": "simulation",
        "config": trial_shaping,
        "collection": full,
        "code_version": code_version(),
    }


def collect_dataset(
    config: CollectionConfig,
    out: str | os.PathLike[str],
    *,
    workers: int = 0,
    resume: bool = False,
    force: bool = False,
    ray_address: str | None = None,
    on_trial: Callable[[TrialOutcome, int, int], None] | None = None,
) -> CollectionReport:
    """Collect every planned trial not yet in ``out``; returns a report.

    ``workers``: 0 = one process per available CPU, 1 = serial in this process. ``ray_address``
    runs the trials as Ray tasks instead (``pip install 'letac[ray]'``; the workers must see
    ``out`` on a shared file system). ``on_trial(outcome, done, total)`` follows progress.
    """
    resolve_objects(config)
    n_workers = resolve_workers(workers)
    if ray_address is not None:
        connect_ray(ray_address)  # fail before anything is written
    writer = DatasetWriter(out, store_metadata(config), force=force, resume=resume)
    plan = plan_trials(config)
    done_ids = writer.completed_trial_ids()
    todo = [s for s in plan if s.trial_id not in done_ids]
    jobs = [(config, spec, str(Path(out))) for spec in todo]
    t0 = time.perf_counter()
    frames = 0
    finished = 0
    cpu_s = 0.0

    def record(outcome: TrialOutcome) -> None:
        nonlocal frames, finished, cpu_s
        frames += outcome.n_frames
        finished += 1
        cpu_s += outcome.cpu_s
        if on_trial is not None:
            on_trial(outcome, finished, len(jobs))

    try:
        if ray_address is not None:
            run_jobs(
                _collect_one, jobs, lambda _job, outcome: record(outcome), workers=1, ray_address=ray_address
            )
        elif n_workers == 1 or len(jobs) <= 1:
            run_jobs(_collect_one, jobs, lambda _job, outcome: record(outcome), workers=1)
        else:
            _run_on_pool(jobs, n_workers, record)
    except KeyboardInterrupt:
        # Counted on disk: a worker may have stored a trial before its outcome came back.
        planned = {s.trial_id for s in plan}
        have = len(writer.completed_trial_ids() & planned)
        raise RunInterrupted(
            f"{have} of {len(plan)} trials are in {out}; rerun the same command with --resume to go on"
        ) from None
    writer.finish()
    serial = ray_address is None and (n_workers == 1 or len(jobs) <= 1)
    return CollectionReport(
        out=str(out),
        trials_planned=len(plan),
        trials_written=finished,
        trials_skipped=len(plan) - len(todo),
        frames_written=frames,
        elapsed_s=time.perf_counter() - t0,
        workers=1 if serial else n_workers,
        cpu_s=cpu_s,
    )


def _run_on_pool(
    jobs: list[tuple[CollectionConfig, TrialSpec, str]],
    n_workers: int,
    record: Callable[[TrialOutcome], None],
) -> None:
    import multiprocessing as mp

    config, out = jobs[0][0], jobs[0][2]
    batches = _batches([spec for _, spec, _ in jobs], config, n_workers)
    # forkserver: children fork from a clean server process, never from this one (whose zarr
    # I/O threads and progress-bar thread must not be forked).
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["letac.collect.runner"])

    def record_batch(_job: Any, outcomes: list[TrialOutcome]) -> None:
        for outcome in outcomes:
            record(outcome)

    run_jobs(
        _collect_batch,
        [(config, batch, out) for batch in batches],
        record_batch,
        workers=n_workers,
        mp_context=ctx,
    )
