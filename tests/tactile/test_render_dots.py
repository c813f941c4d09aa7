"""Marker dots: the square-block and the support-pixel ways of drawing agree where dots do not
overlap, and both match the blend formula evaluated pixel by pixel."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from letac.bench.sim import physics_patches
from letac.physics.objects import load_catalogue
from letac.tactile.render import GelSightRenderer, GelSightStream
from letac.tactile.render.dots import DotStamper
from letac.tactile.render.optics import marker_stamp_table


@pytest.fixture(scope="module")
def renderer() -> GelSightRenderer:
    return GelSightRenderer()


def _layout(ref: np.ndarray, max_shift_px: int, seed: int) -> np.ndarray:
    """Reference centres moved by up to ``max_shift_px`` whole pixels and a random phase."""
    rng = np.random.default_rng(seed)
    whole = (ref >> 3) + rng.integers(-max_shift_px, max_shift_px + 1, size=ref.shape)
    return (whole << 3) + rng.integers(0, 8, size=ref.shape)


def _gel(renderer: GelSightRenderer, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, size=renderer._clean_base.shape, dtype=np.uint8)


def test_squares_equal_support_pixels_for_a_safe_layout(renderer: GelSightRenderer) -> None:
    dots = renderer._dots
    assert dots.half_slack >= 2, "the default marker pitch leaves room between the squares"
    for seed in range(4):
        eighths = _layout(renderer._ref_eighths, dots.half_slack, seed)
        assert dots.squares_safe(dots.shift(eighths))
        gel = _gel(renderer, seed)
        by_squares = gel.copy()
        by_support = gel.copy()
        dots.stamp(by_squares, gel, eighths, squares=True)
        dots.stamp(by_support, gel, eighths, squares=False)
        np.testing.assert_array_equal(by_squares, by_support)
        # erasing brings back the gel exactly, either way
        dots.stamp(by_squares, gel, eighths, erase=True, squares=True)
        dots.stamp(by_support, gel, eighths, erase=True, squares=False)
        np.testing.assert_array_equal(by_squares, gel)
        np.testing.assert_array_equal(by_support, gel)


def test_a_dot_is_the_blend_formula_pixel_by_pixel(renderer: GelSightRenderer) -> None:
    cfg = renderer.config
    stamps, offsets = marker_stamp_table(cfg.marker_radius_mm, renderer._pitch_mm, 8)
    dots = renderer._dots
    gel = _gel(renderer, 7)
    for k, (px, py) in enumerate([(0, 0), (3, 5), (7, 1)]):
        centre = renderer._ref_eighths[k * 13 : k * 13 + 1].copy()
        centre = ((centre >> 3) << 3) + np.array([[px, py]])
        for squares in (True, False):
            out = gel.copy()
            dots.stamp(out, gel, centre, squares=squares)
            ax, ay = (centre[0] >> 3).tolist()
            weight = stamps[py, px]
            for j, dy in enumerate(offsets):
                for i, dx in enumerate(offsets):
                    strength = np.float32(weight[j, i]) * np.float32(cfg.marker_darkness)
                    for c in range(3):
                        old = np.float32(gel[ay + dy, ax + dx, c])
                        ink = strength * np.float32(cfg.marker_rgb[c]) + np.float32(0.5)
                        want = int(old * (np.float32(1.0) - strength) + ink)
                        assert out[ay + dy, ax + dx, c] == want
            changed = np.argwhere((out != gel).any(axis=2))
            if changed.size:
                assert np.abs(changed - [ay, ax]).max() <= offsets[-1]


def test_squares_are_refused_where_they_could_overlap(renderer: GelSightRenderer) -> None:
    dots = renderer._dots
    far = _layout(renderer._ref_eighths, dots.half_slack + 3, 1)
    far[0] = renderer._ref_eighths[0] + (8 * (dots.half_slack + 1), 0)
    assert not dots.squares_safe(dots.shift(far))
    assert not dots.squares_safe(0, dots.half_slack + 1)
    assert dots.squares_safe(0, dots.half_slack)


def test_half_slack_is_the_closest_pair_of_reference_squares() -> None:
    stamps, offsets = marker_stamp_table(0.25, 0.05, 8)
    side = offsets.size
    ref = np.array([[40, 40], [40 + side + 6, 40], [40, 40 + side + 9]], dtype=np.int64) << 3
    dots = DotStamper(stamps, 0.8, (30.0, 30.0, 10.0), (120, 140), ref)
    assert dots.half_slack == 3  # closest pair: side + 6 px apart, so 6 // 2 px to spare each
    single = DotStamper(stamps, 0.8, (30.0, 30.0, 10.0), (120, 140), ref[:1])
    assert single.squares_safe(50)


def test_a_stream_with_far_displaced_dots_still_matches_the_full_render() -> None:
    # a shear large enough that the squares could overlap: the support-pixel way is used
    renderer = GelSightRenderer()
    patch = next(p for p in physics_patches(load_catalogue()) if p is not None)
    big = replace(patch, shear_mm=(2.5, -1.5), stick_ratio=0.2)
    stream = GelSightStream.from_renderer(renderer)
    for seq, p in enumerate([patch, big, patch]):
        got = stream.render(p, seq=seq, with_truth=False).image.astype(int)
        want = renderer.render(p, seq=seq, with_truth=False).image.astype(int)
        assert np.abs(got - want).max() <= 1
        if p is big:
            assert not renderer._dots.squares_safe(renderer._dots.shift(stream._canvases.eighths))
