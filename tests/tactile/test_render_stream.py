"""The incremental renderer (GelSightStream) against the stateless one on physics-made sequences.

Reference: ``GelSightRenderer.render`` of the same patch and ``seq`` (every frame drawn from
scratch). The stream must stay within one grey level of it everywhere, give the same truth, be
bit-identical with a zero shading tolerance, and be deterministic; it must also actually reuse
its work on a held grasp (fewer shading passes than frames).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from letac.errors import ConfigError
from letac.physics import trajectories
from letac.physics.objects import load_catalogue
from letac.sim.scenarios import ScriptedGraspController
from letac.sim.world import GraspWorld
from letac.tactile.render import GelSightRenderer, RenderConfig
from letac.tactile.render.stream import GelSightStream
from letac.types import ContactPatch, Observation, SurfaceKind, SurfaceSpec

Sequence = list[tuple[ContactPatch | None, float]]


def _episode(name: str, trajectory: Any, seed: int, duration_s: float | None = None) -> Sequence:
    """The contact patches a 60 Hz scripted hold episode shows the sensor (hand-over, arm
    trajectory, one second of settling), as ``SimTactileSensor`` would render them."""
    obj = load_catalogue()[name]
    world = GraspWorld(obj, trajectory, seed=seed)
    controller = ScriptedGraspController()
    controller.reset(world.gripper.read_state())
    out: Sequence = []
    while True:
        out.append((world.contact_patch(), world.time_s))
        state = world.gripper.read_state()
        world.gripper.command(controller.step(Observation(time_s=world.time_s, gripper=state, frame=None)))
        world.advance(1.0 / 60.0)
        start = world.trajectory_start_s
        if world.dropped or world.broken or world.time_s > 12.0:
            break
        if duration_s is not None and world.time_s >= duration_s:
            break
        if start is not None and world.time_s >= start + trajectory.duration_s + 1.0:
            break
    return out


@pytest.fixture(scope="module")
def episodes() -> dict[str, Sequence]:
    """Soft full-pad contact under transport, a rigid block shaken, a textured avocado."""
    return {
        "tomato_transport": _episode("tomato", trajectories.transport(), seed=0),
        "rigid_block_shaking": _episode("rigid_block", trajectories.shaking(), seed=1, duration_s=6.0),
        "avocado_transport": _episode("avocado", trajectories.transport(), seed=2, duration_s=6.0),
    }


def _max_diff(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.abs(a.astype(np.int16) - b.astype(np.int16)).max())


def _count_calls(obj: Any, name: str) -> list[int]:
    """Wrap ``obj.name`` so that calls are counted (in the returned one-element list)."""
    calls = [0]
    original: Callable[..., Any] = getattr(obj, name)

    def counting(*args: Any, **kwargs: Any) -> Any:
        calls[0] += 1
        return original(*args, **kwargs)

    setattr(obj, name, counting)
    return calls


@pytest.mark.parametrize("name", ["tomato_transport", "rigid_block_shaking", "avocado_transport"])
def test_stream_frames_are_within_one_grey_level_of_full_renders(
    renderer: GelSightRenderer, episodes: dict[str, Sequence], name: str
) -> None:
    sequence = episodes[name]
    contacts = sum(p is not None for p, _ in sequence)
    assert contacts > 150  # the object was held for seconds
    stream = GelSightStream.from_renderer(renderer)
    shading_passes = _count_calls(stream, "_shade_into")
    worst = 0
    differing = 0
    for seq, (patch, t) in enumerate(sequence):
        incremental = stream.render(patch, seq=seq, time_s=t, with_truth=False)
        full = renderer.render(patch, seq=seq, time_s=t, with_truth=False)
        assert incremental.seq == full.seq and incremental.time_s == full.time_s
        worst = max(worst, _max_diff(incremental.image, full.image))
        differing += int(np.count_nonzero(incremental.image != full.image))
    assert worst <= 1
    # the kept shading is off by well under a level: only rounding flips show
    assert differing < 0.05 * len(sequence) * incremental.image.size
    # and the stream did reuse its shading while the grasp was held
    assert shading_passes[0] < 0.5 * contacts


def test_stream_truth_is_the_renderers(renderer: GelSightRenderer, episodes: dict[str, Sequence]) -> None:
    stream = GelSightStream.from_renderer(renderer)
    for seq, (patch, t) in enumerate(episodes["rigid_block_shaking"][::3]):
        a = stream.render(patch, seq=seq, time_s=t).truth
        b = renderer.render(patch, seq=seq, time_s=t).truth
        assert a is not None and b is not None
        np.testing.assert_array_equal(a.marker_px, b.marker_px)
        np.testing.assert_array_equal(a.depth_mm, b.depth_mm)
        np.testing.assert_array_equal(a.contact_mask, b.contact_mask)
        assert (a.normal_force_n, a.shear_force_n) == (b.normal_force_n, b.shear_force_n)


def test_zero_tolerance_stream_is_bit_identical(
    renderer: GelSightRenderer, episodes: dict[str, Sequence]
) -> None:
    stream = GelSightStream.from_renderer(renderer, shading_tolerance_dn=0.0)
    for seq, (patch, t) in enumerate(episodes["tomato_transport"][:200]):
        a = stream.render(patch, seq=seq, time_s=t, with_truth=False).image
        np.testing.assert_array_equal(a, renderer.render(patch, seq=seq, with_truth=False).image)


def test_noise_free_stream_equals_full_render_to_one_level(episodes: dict[str, Sequence]) -> None:
    quiet = GelSightRenderer(RenderConfig(noise_std=0.0))
    stream = GelSightStream.from_renderer(quiet)
    for seq, (patch, _t) in enumerate(episodes["avocado_transport"][::2]):
        a = stream.render(patch, seq=seq, with_truth=False).image
        assert _max_diff(a, quiet.render(patch, seq=seq, with_truth=False).image) <= 1


def test_stream_is_deterministic_and_reset_forgets(
    renderer: GelSightRenderer, episodes: dict[str, Sequence]
) -> None:
    sequence = episodes["tomato_transport"][::2]
    first, second = GelSightStream.from_renderer(renderer), GelSightStream(renderer.config)
    images = []
    for seq, (patch, _t) in enumerate(sequence):
        a = first.render(patch, seq=seq, with_truth=False).image
        np.testing.assert_array_equal(a, second.render(patch, seq=seq, with_truth=False).image)
        images.append(a)
    first.reset()
    for seq, (patch, _t) in enumerate(sequence):
        np.testing.assert_array_equal(first.render(patch, seq=seq, with_truth=False).image, images[seq])


def test_streams_are_independent_and_share_the_renderers_look(
    renderer: GelSightRenderer, episodes: dict[str, Sequence]
) -> None:
    stream = GelSightStream.from_renderer(renderer)
    other = stream.stream()
    patches = [p for p, _ in episodes["rigid_block_shaking"] if p is not None]
    stream.render(patches[40], seq=1)  # puts state into one stream only
    np.testing.assert_array_equal(other.reference_frame().image, renderer.reference_frame().image)
    np.testing.assert_array_equal(
        other.render(patches[80], seq=2).image, renderer.render(patches[80], seq=2).image
    )
    # no contact: the plain frame, whatever the stream holds
    np.testing.assert_array_equal(stream.render(None, seq=7).image, renderer.render(None, seq=7).image)


def test_noise_is_added_over_the_markers_too(renderer: GelSightRenderer) -> None:
    # two noise frames of the same (no-contact) scene differ by sqrt(2) x noise_std everywhere,
    # in the dark marker cores as on the plain gel (the camera adds its noise to what it sees)
    a = renderer.render(None, seq=3).image.astype(np.float64)
    b = renderer.render(None, seq=4).image.astype(np.float64)
    diff = a - b
    ref = renderer.marker_ref_px
    ys, xs = np.mgrid[0 : a.shape[0], 0 : a.shape[1]]
    core = np.zeros(a.shape[:2], dtype=bool)
    for x, y in ref:
        core |= (xs - x) ** 2 + (ys - y) ** 2 <= 1.5**2
    plain = np.ones_like(core)
    for x, y in ref:
        plain &= (xs - x) ** 2 + (ys - y) ** 2 > 6.0**2
    expected = np.sqrt(2.0) * renderer.config.noise_std
    assert float(diff[core].std()) == pytest.approx(expected, rel=0.15)
    assert float(diff[plain].std()) == pytest.approx(expected, rel=0.1)


def test_shading_tolerance_must_stay_below_one_level(renderer: GelSightRenderer) -> None:
    with pytest.raises(ConfigError, match="shading_tolerance_dn"):
        GelSightStream.from_renderer(renderer, shading_tolerance_dn=1.0)
    with pytest.raises(ConfigError, match="shading_tolerance_dn"):
        GelSightStream(shading_tolerance_dn=-0.1)


def test_patches_closer_than_the_approach_resolution_share_the_gel_geometry(
    renderer: GelSightRenderer,
) -> None:
    # a rigid press 0.1 % deeper renders the same dent shape, scaled to its own depth
    base = _rigid_press(0.40)
    deeper = dataclasses.replace(base, gel_depth_mm=0.4004, squeeze_mm=0.4004)
    a, b = renderer.render(base, seq=0).truth, renderer.render(deeper, seq=0).truth
    assert a is not None and b is not None
    assert float(a.depth_mm.max()) == pytest.approx(0.40, rel=5e-3)
    np.testing.assert_allclose(b.depth_mm, a.depth_mm * np.float32(0.4004 / 0.40), atol=1e-6)
    assert float(b.depth_mm.max()) > float(a.depth_mm.max())


def _rigid_press(depth_mm: float) -> ContactPatch:
    spec = SurfaceSpec(kind=SurfaceKind.SPHERE, radius_mm=6.0)
    return ContactPatch(surface=spec, gel_depth_mm=depth_mm, squeeze_mm=depth_mm, conformity=0.0)
