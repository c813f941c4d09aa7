"""The simulator benchmark behind ``letac bench sim --json``.

``render_fps_240x320``: median frames per second of the GelSight renderer at 240 x 320 over the
contact patches the physics produces for every catalogue object at several forces (one frame in
eight without contact), ground truth included, each frame rendered from scratch
(``GelSightRenderer.render``), in the calling thread. ``episode_realtime_factor``: simulated
seconds per wall second of a 60 Hz episode (hand-over, transport, settle) of the tomato with the
scripted hold grasp and a frame rendered every control step, the way the simulator's sensor
renders (an incremental ``SimulatedGelSight.stream()`` per episode, no ground truth: the
controllers never see it, ``letac.runtime.sim_run`` and the Gymnasium environment switch it off).
Side by side, in the same process: the same episode with every frame rendered from scratch,
with ground truth, with the camera at 25 fps and without rendering (physics alone), the render
cost per control step that follows, and the mean cost of one 1 kHz physics step. Pin the process
to one core for one-core numbers.
"""

from __future__ import annotations

import platform
import statistics
import time
from typing import Any

from letac.physics import trajectories
from letac.physics.gripper import GripperLimits
from letac.physics.objects import ObjectSpec, load_catalogue
from letac.physics.trajectories import ArmTrajectory
from letac.sim.scenarios import ScriptedGraspController
from letac.sim.world import GraspWorld
from letac.types import ContactPatch, Observation

__all__ = ["episode_realtime_factor", "physics_patches", "render_fps", "run_sim_benchmark"]


def physics_patches(
    objects: dict[str, ObjectSpec],
    forces_n: tuple[float, ...] = (2.0, 6.0, 15.0),
    seed: int = 0,
    trajectory: ArmTrajectory | None = None,
) -> list[ContactPatch]:
    """Contact patches the physics produces for each object at each grip force (seeded hand-over
    poses, gravity loading the contact) - realistic input for renderer benchmarks."""
    from letac.tactile.render import GelSightRenderer

    patches: list[ContactPatch] = []
    for i, (_name, obj) in enumerate(sorted(objects.items())):
        for j, force in enumerate(forces_n):
            probe = GraspWorld(obj, trajectory, seed=seed + 97 * i + j, hand_over=False)
            squeeze = probe.law.squeeze_at(force)
            world = GraspWorld(
                obj,
                trajectory,
                seed=seed + 97 * i + j,
                hand_over=False,
                initial_width_mm=max(obj.width_mm - squeeze, 0.0),
                gripper_limits=GripperLimits(force_noise_n=0.0, min_force_n=0.5),
                setup=probe.setup,
            )
            world.advance(0.002)
            patch = world.contact_patch()
            if patch is not None and GelSightRenderer.dents(patch):  # touching, not a near patch
                patches.append(patch)
    return patches


def render_fps(n_frames: int = 300, repeats: int = 5) -> float:
    """Median renderer frames/s over physics-made patches (see the module docstring)."""
    from letac.tactile.render import GelSightRenderer

    renderer = GelSightRenderer()
    patches: list[ContactPatch | None] = list(physics_patches(load_catalogue()))
    patches = [None if i % 8 == 7 else p for i, p in enumerate(patches)]
    for i, p in enumerate(patches):  # warm caches (texture tiles, LUTs)
        renderer.render(p, seq=i)
    rates = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        for i in range(n_frames):
            renderer.render(patches[i % len(patches)], seq=i, time_s=i / 60.0)
        rates.append(n_frames / (time.perf_counter() - t0))
    return float(statistics.median(rates))


def episode_realtime_factor(
    object_name: str = "tomato",
    *,
    rate_hz: float = 60.0,
    render: bool = True,
    camera_fps: float | None = None,
    repeats: int = 5,
    seed: int = 0,
    incremental: bool = True,
    with_truth: bool = False,
    warmup: int = 1,
) -> tuple[float, float]:
    """(median simulated-s per wall-s, simulated seconds per episode) of the scripted hold episode.

    ``warmup`` episodes run first, untimed (the first episode of a process pays one-time costs:
    OpenCV's and numpy's first calls, the renderer's lazily made tables), then ``repeats`` timed
    ones with seeds ``seed``, ``seed + 1``, ...; the median is taken over the timed ones.

    ``incremental``: the world's sensor renders with a fresh ``renderer.stream()`` per episode;
    else every control step renders the world's contact from scratch (``renderer.render``, the
    baseline; with ``camera_fps`` set only the incremental sensor follows the camera rate).
    ``with_truth``: frames carry ground truth.
    """
    from letac.tactile.render import GelSightRenderer, SimulatedGelSight

    obj = load_catalogue()[object_name]
    renderer = GelSightRenderer() if render else None
    factors = []
    sim_s = 0.0
    n_warmup = max(0, warmup)
    for r in range(-n_warmup, max(1, repeats)):
        traj = trajectories.transport()
        # the sensor renders through a stream of its own; the full-render baseline bypasses it
        stream = (
            SimulatedGelSight(renderer=renderer).stream() if renderer is not None and incremental else None
        )
        world = GraspWorld(obj, traj, renderer=stream, seed=seed + abs(r), frame_rate_hz=camera_fps)
        world.sensor.with_truth = with_truth
        controller = ScriptedGraspController()
        controller.reset(world.gripper.read_state())
        period = 1.0 / rate_hz
        seq = 0
        t0 = time.perf_counter()
        while True:
            state = world.gripper.read_state()
            frame = None
            if stream is not None:
                frame = world.sensor.read_frame()
            elif renderer is not None:
                frame = renderer.render(
                    world.contact_patch(), time_s=world.time_s, seq=seq, with_truth=with_truth
                )
                seq += 1
            world.gripper.command(
                controller.step(Observation(time_s=world.time_s, gripper=state, frame=frame))
            )
            world.advance(period)
            start = world.trajectory_start_s
            if world.dropped or world.broken:
                break
            if start is not None and world.time_s >= start + traj.duration_s + 1.0:
                break
            if world.time_s > 30.0:
                break
        wall = time.perf_counter() - t0
        if r < 0:
            continue  # warm-up
        sim_s = world.time_s
        factors.append(sim_s / wall)
    return float(statistics.median(factors)), sim_s


def physics_step_us(steps: int = 20000) -> float:
    """Mean wall time of one 1 kHz physics step while holding the box of beads under shaking, us."""
    obj = load_catalogue()["box_of_beads"]
    world = GraspWorld(
        obj, trajectories.shaking(), seed=0, hand_over=False, initial_width_mm=obj.width_mm - 2.0
    )
    t0 = time.perf_counter()
    world.advance(steps * 1e-3)
    return (time.perf_counter() - t0) / steps * 1e6


def run_sim_benchmark(repeats: int = 5) -> dict[str, Any]:
    """All simulator figures as one JSON-ready dict; every timing is the median of ``repeats``
    runs (episodes: after one untimed warm-up episode)."""
    from letac.bench.render import benchmark_render_fps

    fps = render_fps(repeats=repeats)
    rt_render, sim_s = episode_realtime_factor(render=True, repeats=repeats)
    rt_full, _ = episode_realtime_factor(render=True, incremental=False, repeats=repeats)
    rt_truth, _ = episode_realtime_factor(render=True, with_truth=True, repeats=repeats)
    rt_camera, _ = episode_realtime_factor(render=True, camera_fps=25.0, repeats=repeats)
    rt_physics, _ = episode_realtime_factor(render=False, repeats=repeats)
    step_ms = 1e3 / 60.0

    def render_ms(factor: float) -> float:
        return step_ms / factor - step_ms / rt_physics

    return {
        "render_fps_240x320": round(fps, 1),
        "render_fps_240x320_renderer_patches": round(benchmark_render_fps(repeats=repeats), 1),
        "episode_realtime_factor": round(rt_render, 2),
        "episode_realtime_factor_full_render": round(rt_full, 2),
        "episode_realtime_factor_with_truth": round(rt_truth, 2),
        "episode_realtime_factor_camera_25fps": round(rt_camera, 2),
        "episode_realtime_factor_physics_only": round(rt_physics, 2),
        # the incremental sensor against rendering every frame from scratch, run side by side
        "episode_speedup_vs_full_render": round(rt_render / rt_full, 2),
        "episode_render_ms_per_step": round(render_ms(rt_render), 3),
        "episode_render_ms_per_step_full_render": round(render_ms(rt_full), 3),
        "physics_step_us": round(physics_step_us(), 2),
        "repeats": repeats,
        "episode_sim_s": round(sim_s, 3),
        "episode": "tomato, transport, scripted hold grasp, 60 Hz control, incremental sensor, no truth",
        "render_bound_realtime_factor": round(fps / 60.0, 2),
        "python": platform.python_version(),
        "note": "medians; one process, calling thread; pin with taskset -c N for one-core figures",
    }
