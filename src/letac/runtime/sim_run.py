"""One simulated episode end to end: object + arm trajectory -> GraspWorld, its SimClock, the
perception stream, a controller from the registry, :func:`letac.runtime.loop.run_episode`.

This is what ``letac run --sim`` and the experiment runner call. The simulator's truth (slip,
true force, dropped, broken, ...) is recorded per tick under ``world``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from letac.config import require, to_mapping
from letac.control.registry import make_controller
from letac.errors import ConfigError
from letac.runtime.loop import EpisodeRecord, TickObserver, run_episode
from letac.runtime.safety import SafetyLimits

__all__ = [
    "TRAJECTORIES",
    "EpisodeOutcome",
    "SimEpisodeSpec",
    "episode_outcome",
    "episode_phases",
    "load_objects",
    "make_trajectory",
    "run_sim_episode",
]

TRAJECTORIES: tuple[str, ...] = ("transport", "shake", "collision", "hold")


@dataclass(frozen=True)
class SimEpisodeSpec:
    """What to simulate. ``duration_s`` None: until ``settle_s`` after the arm trajectory ends
    (or 0.5 s after a drop or breakage), at most the hand-over timeout + arm delay + trajectory +
    settle time. ``keep_frames_every``: keep every n-th frame for the
    video (0: none). ``preset`` applies to ``mpc`` and ``pd`` (``paper`` or ``authors-code``)."""

    object_name: str
    controller: str
    trajectory: str = "transport"
    seed: int = 0
    duration_s: float | None = None
    settle_s: float = 2.0
    preset: str = "paper"
    keep_frames_every: int = 1
    rate_hz: float | None = None

    def __post_init__(self) -> None:
        require(self.trajectory in TRAJECTORIES, f"trajectory must be one of {', '.join(TRAJECTORIES)}")
        require(self.duration_s is None or self.duration_s > 0.0, "duration_s must be > 0")
        require(self.settle_s >= 0.0, "settle_s must be >= 0")
        require(self.keep_frames_every >= 0, "keep_frames_every must be >= 0")


def load_objects(objects_file: str | Path | None = None) -> dict[str, Any]:
    """The shipped catalogue, plus (overriding by name) the objects of a user's TOML file."""
    from letac.physics.objects import load_catalogue, load_objects_toml

    objects = dict(load_catalogue())
    if objects_file is not None:
        objects.update(load_objects_toml(objects_file))
    return objects


def make_trajectory(name: str) -> Any:
    """The arm trajectory of an experiment: transport, shake, collision (or hold: no motion)."""
    from letac.physics import trajectories

    factories: dict[str, Callable[[], Any]] = {
        "transport": trajectories.transport,
        "shake": trajectories.shaking,
        "collision": trajectories.collision,
        "hold": trajectories.hold,
    }
    try:
        return factories[name]()
    except KeyError:
        raise ConfigError(f"unknown trajectory {name!r}; choose one of {', '.join(TRAJECTORIES)}") from None


_PROFILED: dict[str, Any] = {}


def profiled_sensor(profile: str | Path, seed: int) -> Any:
    """The simulated sensor on a profile ("default": the shipped one), on the recording that
    ``seed`` picks; built once per process and profile (the tables are shared)."""
    from letac.tactile.render import SimulatedGelSight
    from letac.tactile.render.profile import shared_profile

    key = str(profile)
    if key not in _PROFILED:
        _PROFILED[key] = SimulatedGelSight(profile=shared_profile(key))
    return _PROFILED[key].with_recording(seed)


def run_sim_episode(
    spec: SimEpisodeSpec,
    *,
    model: Any | None = None,
    objects_file: str | Path | None = None,
    controller_config: Any | None = None,
    safety: SafetyLimits | None = None,
    sensor_profile: str | Path | None = None,
    on_tick: TickObserver | None = None,
) -> EpisodeRecord:
    """Simulate one episode. ``model`` is the LeTac runtime model (``"standin"`` builds the
    stand-in from the sensor's reference frame); unused by the other controllers.
    ``sensor_profile`` renders on a real sensor's profile (a TOML, or "default"), on the
    recording the episode's seed picks. ``on_tick`` sees every tick as it happens (e.g. a
    :class:`letac.runtime.rerun_log.RerunLogger`)."""
    from letac.sim.world import GraspWorld, SimClock
    from letac.tactile.features import TactileFeatureStream

    objects = load_objects(objects_file)
    if spec.object_name not in objects:
        raise ConfigError(
            f"unknown object {spec.object_name!r}; choose one of {', '.join(sorted(objects))} "
            "or add it with --objects-file FILE"
        )
    trajectory = make_trajectory(spec.trajectory)
    sensor = profiled_sensor(sensor_profile, spec.seed) if sensor_profile is not None else None
    world = GraspWorld(objects[spec.object_name], trajectory, seed=spec.seed, renderer=sensor)
    world.sensor.with_truth = False  # controllers never see the truth; rendering is faster without
    clock = SimClock(world)
    reference = world.sensor.reference_frame().image
    if spec.controller == "letac" and isinstance(model, str) and model == "standin":
        from letac.control.standin import standin_model

        model = standin_model(reference)
    controller = make_controller(spec.controller, model=model, config=controller_config, preset=spec.preset)
    setup = world.setup
    # upper bound: hand-over timeout, arm start delay, the trajectory, the settling time
    max_duration = (
        setup.handover_timeout_s + setup.trajectory_delay_s + float(trajectory.duration_s) + spec.settle_s
    )
    duration = spec.duration_s if spec.duration_s is not None else max_duration
    traj_len = float(trajectory.duration_s)

    failed_at: list[float] = []

    def finished() -> bool:
        if spec.duration_s is not None:
            return False
        if world.dropped or world.broken:
            if not failed_at:
                failed_at.append(world.time_s)
            return world.time_s >= failed_at[0] + 0.5
        start = world.trajectory_start_s
        return start is not None and world.time_s >= start + traj_len + spec.settle_s

    limits = world.gripper_dynamics.limits
    if safety is None:
        # In simulation the guard sits at the gripper's own force limit, so the baselines can show
        # the paper's "reach force limit" failure; on hardware the CLI uses a lower guard.
        safety = SafetyLimits(width_max_mm=float(limits.max_width_mm), force_max_n=float(limits.max_force_n))
    features = TactileFeatureStream()  # for every controller: the records show c and d
    meta = {
        "object": spec.object_name,
        "trajectory": spec.trajectory,
        "seed": spec.seed,
        "spec": to_mapping(spec),
        "safety": to_mapping(safety),
        "controller_config": _config_of(controller),
        "sim": True,
    }
    episode = run_episode(
        controller,
        world.gripper,
        world.sensor,
        clock,
        features=features,
        duration_s=duration,
        rate_hz=spec.rate_hz,
        safety=safety,
        world_status=lambda: world.status,
        seed=spec.seed,
        reference_image=reference,
        keep_frames_every=spec.keep_frames_every,
        meta=meta,
        stop_when=finished,
        on_tick=on_tick,
    )
    final = world.status
    episode.meta["final_status"] = to_mapping(final)
    episode.meta["release_time_s"] = world.release_time_s
    episode.meta["trajectory_start_s"] = world.trajectory_start_s
    episode.meta["trajectory_duration_s"] = traj_len
    return episode


def episode_phases(meta: dict[str, Any], end_s: float) -> list[tuple[str, float, float]]:
    """The phases of a simulated episode as (name, start s, end s), from its meta and last time.

    ``closing`` until the hand lets go (``release_time_s``), ``hand-over`` until the arm starts,
    then the trajectory (e.g. ``shake``), then ``settling``. Phases that never began are left out.
    """
    release = meta.get("release_time_s")
    start = meta.get("trajectory_start_s")
    length = meta.get("trajectory_duration_s")
    name = str(meta.get("trajectory", "trajectory"))
    marks: list[tuple[str, float]] = [("closing", 0.0)]
    if release is not None:
        marks.append(("hand-over", float(release)))
    if start is not None:
        marks.append((name, float(start)))
        if length is not None:
            marks.append(("settling", float(start) + float(length)))
    phases = []
    for k, (label, t0) in enumerate(marks):
        t1 = marks[k + 1][1] if k + 1 < len(marks) else end_s
        if t0 < end_s:
            phases.append((label, t0, min(t1, end_s)))
    return phases


@dataclass(frozen=True)
class EpisodeOutcome:
    """How a simulated grasp ended: ``failure`` "none", "drop" or "broken", when and in which phase."""

    failure: str
    time_s: float | None
    phase: str | None

    def line(self) -> str:
        """``held: no drop or breakage`` or ``FAILED: dropped at t = 8.1 s (hand-over)``."""
        if self.failure == "none":
            return "held: no drop or breakage"
        verb = "dropped" if self.failure == "drop" else "broke"
        return f"FAILED: {verb} at t = {self.time_s:.1f} s ({self.phase})"


def episode_outcome(episode: EpisodeRecord) -> EpisodeOutcome:
    """The first drop or breakage of a simulated episode (its ``world.dropped/broken`` columns)."""
    if not episode.ticks:
        return EpisodeOutcome("none", None, None)
    t = episode.column("time_s")
    events = []
    for failure, column in (("drop", "world.dropped"), ("broken", "world.broken")):
        hit = episode.column(column) > 0.5
        if hit.any():
            events.append((float(t[int(hit.argmax())]), failure))
    if not events:
        return EpisodeOutcome("none", None, None)
    at, failure = min(events)
    phase = next((n for n, a, b in episode_phases(episode.meta, float("inf")) if a <= at < b), None)
    return EpisodeOutcome(failure, at, phase)


def _config_of(controller: Any) -> Any:
    config = getattr(controller, "config", None)
    try:
        return to_mapping(config) if config is not None else None
    except Exception:
        return repr(config)
