"""letac.sensor.measure against known truth: rendered and drawn lattices, injected noise, known
shifts, imprints and trial widths."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from letac.errors import InputError
from letac.sensor.measure import (
    brightness_change_dn,
    contact_appearance,
    dots_closed,
    footprint_shift_px,
    frame_size,
    imprint_area_fraction,
    imprint_shape,
    load_response_dn_per_mm,
    marker_lattice,
    marker_mask,
    marker_shift_px,
    mean_frame,
    reference_tracker,
    squeeze_window,
    still_difference,
    still_footprint,
    still_imprint_area,
    temporal_noise,
    track_markers,
    within_group_correlation,
)
from letac.tactile.render import GelSightRenderer, RenderConfig
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec


def drawn_lattice(
    shape: tuple[int, int], spacing: tuple[float, float], angle_deg: float, radius_px: int
) -> tuple[np.ndarray, int, int]:
    """A flat grey frame with dark dots on a rotated lattice (drawn, not rendered), and the
    numbers of lattice columns and rows holding at least half as many of the dots drawn well
    inside the frame as the median column / row (the definition of :class:`MarkerLattice`)."""
    h, w = shape
    img = np.full((h, w, 3), (150, 160, 90), dtype=np.uint8)
    a = math.radians(angle_deg)
    ax = np.array([math.cos(a), math.sin(a)]) * spacing[0]
    ay = np.array([-math.sin(a), math.cos(a)]) * spacing[1]
    centre = np.array([w / 2.0, h / 2.0])
    cols: list[int] = []
    rows: list[int] = []
    for i in range(-12, 13):
        for j in range(-12, 13):
            x, y = centre + i * ax + j * ay
            if 10 <= x <= w - 11 and 10 <= y <= h - 11:
                cv2.circle(img, (round(x * 8), round(y * 8)), radius_px * 8, (30, 35, 10), -1, cv2.LINE_AA, 3)
                cols.append(i)
                rows.append(j)

    def lines(idx: list[int]) -> int:
        counts = np.unique(idx, return_counts=True)[1]
        return int(np.count_nonzero(counts >= 0.5 * np.median(counts)))

    return img, lines(cols), lines(rows)


def test_lattice_of_a_drawn_rotated_grid() -> None:
    img, cols, rows = drawn_lattice((240, 320), (24.0, 18.0), 4.0, 3)
    lat = marker_lattice(img)
    assert (lat.cols, lat.rows) == (cols, rows)
    assert lat.spacing_x_px == pytest.approx(24.0, abs=0.3)
    assert lat.spacing_y_px == pytest.approx(18.0, abs=0.3)
    assert lat.orientation_deg == pytest.approx(4.0, abs=0.3)
    # a disc of radius 3 px: 7 px across at half depth (anti-aliased edge)
    assert 6.0 <= lat.dot_w_px <= 7.0 and 6.0 <= lat.dot_h_px <= 7.0
    # the core's mean colour: the dot's own colour at its centre, towards the background at its
    # half-maximum edge, so between the two and nearer the dot
    dot, background = np.array([30, 35, 10]), np.array([150, 160, 90])
    rgb = np.array(lat.dot_rgb)
    assert np.all(rgb >= dot) and np.all(rgb <= dot + 0.25 * (background - dot))


@pytest.mark.parametrize("config", [RenderConfig(noise_std=0.0), RenderConfig.letac_dataset_224()])
def test_lattice_of_the_rendered_sensor_matches_its_config(config: RenderConfig) -> None:
    frame = GelSightRenderer(config).reference_frame()
    lat = marker_lattice(frame.image)
    pitch_x = config.marker_pitch_mm / config.mm_per_px
    pitch_y = config.marker_pitch_mm / (config.mm_per_px_y or config.mm_per_px)
    assert lat.spacing_x_px == pytest.approx(pitch_x, rel=0.01)
    assert lat.spacing_y_px == pytest.approx(pitch_y, rel=0.01)
    assert abs(lat.orientation_deg) < 0.5
    truth = frame.truth
    assert truth is not None
    ref = truth.marker_ref_px[truth.marker_visible]
    assert lat.cols == len(np.unique(np.rint((ref[:, 0] - ref[:, 0].min()) / pitch_x)))
    assert lat.rows == len(np.unique(np.rint((ref[:, 1] - ref[:, 1].min()) / pitch_y)))
    diameter_x = 2 * config.marker_radius_mm / config.mm_per_px
    diameter_y = 2 * config.marker_radius_mm / (config.mm_per_px_y or config.mm_per_px)
    assert abs(lat.dot_w_px - diameter_x) <= 1.5 and abs(lat.dot_h_px - diameter_y) <= 1.5
    assert frame_size(frame.image) == (config.height_px, config.width_px)


def test_temporal_noise_recovers_injected_std(rng: np.random.Generator) -> None:
    sigma = np.array([1.0, 2.0, 3.5])
    base = np.full((64, 80, 3), 128.0)
    trials = [
        np.clip(np.rint(base + rng.normal(0.0, 1.0, (6, 64, 80, 3)) * sigma), 0, 255).astype(np.uint8)
        for _ in range(3)
    ]
    noise = temporal_noise(trials)
    # rounding to integers adds 1/12 DN^2 of variance to each frame
    expect = np.sqrt(2.0 * (sigma**2 + 1.0 / 12.0))
    assert noise.diff_std_dn == pytest.approx(tuple(expect), rel=0.03)
    assert noise.frame_std_dn == pytest.approx(tuple(expect / math.sqrt(2.0)), rel=0.03)
    assert noise.n_pairs == 15
    # a global flicker between frames is not noise
    flicker = [t.copy() for t in trials]
    flicker[0][1::2] += 3
    assert temporal_noise(flicker).diff_std_dn == pytest.approx(noise.diff_std_dn, rel=0.01)
    with pytest.raises(InputError):
        temporal_noise([trials[0][:1]])


def test_temporal_noise_of_the_renderer() -> None:
    config = RenderConfig()
    renderer = GelSightRenderer(config)
    frames = np.stack([renderer.render(None, seq=k, with_truth=False).image for k in range(8)])
    noise = temporal_noise([frames])
    expect = math.sqrt(2.0 * (config.noise_std**2 + 1.0 / 12.0))
    assert noise.diff_std_dn == pytest.approx((expect,) * 3, rel=0.05)


def _shifted(image: np.ndarray, dx: float, dy: float) -> np.ndarray:
    m = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]])
    return np.asarray(cv2.warpAffine(image, m, image.shape[1::-1], borderMode=cv2.BORDER_REPLICATE), np.uint8)


def test_marker_shift_of_a_translated_frame() -> None:
    ref = GelSightRenderer(RenderConfig(noise_std=0.0)).reference_frame().image
    frames = np.stack([_shifted(ref, 0.4 * k, 0.3 * k) for k in range(5)])
    shift = marker_shift_px(ref, frames)
    assert shift == pytest.approx([0.5 * k for k in range(5)], abs=0.08)
    # a prepared tracker gives the same and is left as it was
    tracker = reference_tracker(ref)
    before = tracker.reference_px.copy()
    _, pos, valid, ok = track_markers(tracker, frames)
    assert ok.all() and valid.mean() > 0.9
    _, pos2, _, _ = track_markers(tracker, frames)
    assert np.array_equal(pos, pos2) and np.array_equal(tracker.reference_px, before)


def test_marker_shift_follows_the_renderers_truth() -> None:
    renderer = GelSightRenderer(RenderConfig.letac_dataset_224())
    ref = renderer.reference_frame()
    patch = ContactPatch(
        surface=SurfaceSpec(kind=SurfaceKind.BOX, size_mm=(8.0, 8.0), fillet_mm=1.0),
        gel_depth_mm=0.3,
        squeeze_mm=0.3,
        conformity=0.0,
        shear_mm=(0.08, 0.05),
        normal_force_n=8.0,
    )
    frames = [renderer.render(patch, seq=k) for k in range(1, 4)]
    shift = marker_shift_px(ref.image, np.stack([f.image for f in frames]))
    for f, got in zip(frames, shift, strict=True):
        assert f.truth is not None
        vis = f.truth.marker_visible
        d = f.truth.marker_disp_px[vis]
        assert got == pytest.approx(float(np.median(np.hypot(d[:, 0], d[:, 1]))), abs=0.15)


def test_imprint_area_and_brightness_of_a_known_step() -> None:
    h, w = 60, 80
    ref = np.full((h, w, 3), 100.0, dtype=np.float32)
    frame = np.full((h, w, 3), 103, dtype=np.uint8)  # a global +3 DN offset
    frame[10:30, 20:60] += 10  # the imprint: 20 x 40 px, +10 DN grey
    area = 20 * 40 / (h * w)
    assert imprint_area_fraction(frame, ref) == pytest.approx(area)
    assert brightness_change_dn(frame, ref) == pytest.approx((3 + 10 * area,) * 3)
    # a masked region counts neither in the imprint nor in the pixels it is a fraction of
    masked = np.zeros((h, w), dtype=bool)
    masked[:, :40] = True
    look = contact_appearance(frame, ref, masked)
    assert look.area_fraction == pytest.approx(20 * 20 / (h * 40))
    assert look.offset_dn == pytest.approx(3.0)
    assert not look.imprint[masked].any()
    assert look.excess_dn[15, 50] == pytest.approx(5.0) and look.excess_dn[15, 30] == 0.0
    # below the threshold: no imprint
    assert imprint_area_fraction(frame, ref, threshold_dn=10.5) == 0.0
    with pytest.raises(InputError):
        imprint_area_fraction(frame.astype(np.float32), ref)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        imprint_area_fraction(frame, ref[:-1])


def test_marker_mask_covers_discs_at_both_positions() -> None:
    mask = marker_mask((40, 50), [np.array([[10.0, 10.0]]), np.array([[30.2, 20.0], [np.nan, 1.0]])], 2.0)
    assert mask[10, 10] and mask[10, 12] and not mask[10, 13]
    assert mask[20, 30] and mask[22, 30] and not mask[23, 30]
    assert int(mask.sum()) == 2 * 13  # two discs of radius 2 (13 px each)


def test_imprint_shape_of_a_rectangle() -> None:
    mask = np.zeros((100, 120), dtype=bool)
    mask[20:30, 70:110] = True  # 40 wide, 10 tall; centre (89.5, 24.5); frame centre (59.5, 49.5)
    shape = imprint_shape(mask)
    assert shape.n_px == 400
    assert (shape.centroid_dx_px, shape.centroid_dy_px) == pytest.approx((30.0, -25.0))
    assert shape.centroid_offset_px == pytest.approx(math.hypot(30.0, 25.0))
    assert shape.elongation == pytest.approx(4.0)
    # weights: the centroid moves towards the heavier part
    weights = mask.astype(np.float32)
    weights[20:30, 100:110] = 4.0  # x 70..99 weigh 300 in all (mean x 84.5), x 100..109 weigh 400 (104.5)
    assert imprint_shape(weights).centroid_dx_px == pytest.approx((300 * 84.5 + 400 * 104.5) / 700 - 59.5)
    few = np.zeros((100, 120), dtype=bool)
    few[5, :20] = True
    assert math.isnan(imprint_shape(few).elongation) and imprint_shape(few, min_px=10).elongation > 10
    with pytest.raises(InputError):
        imprint_shape(-weights)


def test_squeeze_window() -> None:
    win = squeeze_window([10.0, 10.0, 10.005, 10.2, 10.4], 11.0)
    assert (win.margin_mm, win.n_frames, win.still_frames) == (pytest.approx(1.0), 5, 3)
    assert math.isnan(squeeze_window([9.0, 9.5], math.nan).margin_mm)
    assert squeeze_window([9.0, 9.0], 9.5).still_frames == 2
    with pytest.raises(InputError):
        squeeze_window([], 1.0)


def test_mean_frame_refuses_mixed_sizes() -> None:
    a = np.zeros((2, 4, 5, 3), dtype=np.uint8)
    b = np.full((4, 5, 3), 6, dtype=np.uint8)
    assert mean_frame([a, b]) == pytest.approx(np.full((4, 5, 3), 2.0))
    with pytest.raises(InputError):
        mean_frame([a, np.zeros((4, 6, 3), dtype=np.uint8)])
    with pytest.raises(InputError):
        mean_frame([])


def test_the_imprint_disc_recovers_a_linear_colour_ramp() -> None:
    """An imprint whose colour changes linearly across it (a flattened dome seen through a linear
    shading response) gives back the ramp's slopes per channel, whatever its offset, also with a
    bright rim round the disc (the bulge's ridge: strong, but eroded away before the fit)."""
    from letac.sensor.measure import contact_appearance, imprint_disc

    h, w = 120, 160
    reference = np.full((h, w, 3), 120.0, dtype=np.float32)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    inside = (xx - 90.0) ** 2 + (yy - 50.0) ** 2 < 35.0**2
    slopes = np.array([[0.4, -0.2], [0.0, 0.3], [-0.3, 0.1]], dtype=np.float32)  # DN/px: (x, y)
    radius = np.hypot(xx - 90.0, yy - 50.0)
    rim = (radius >= 35.0) & (radius < 39.0)
    frame = reference.copy()
    for c in range(3):
        ramp = slopes[c, 0] * (xx - 90.0) + slopes[c, 1] * (yy - 50.0) - 9.0
        frame[..., c] += np.where(inside, ramp, 0.0) + np.where(rim, 40.0 * (xx - 90.0) / 39.0, 0.0)
    image = np.clip(frame + 0.5, 0, 255).astype(np.uint8)
    look = contact_appearance(image, reference, threshold_dn=2.0)
    # the imprint is where the grey change exceeds the threshold: the disc (offset 9 DN plus ramps)
    disc = imprint_disc(image, reference, look)
    assert disc is not None
    np.testing.assert_allclose(disc.slopes_dn_per_px, slopes, atol=0.02)
    # the same disc's place (unweighted, from the frame centre) and its contrast with the view
    # beyond it: the ramps average out about the disc's centre, the -9 DN offset stays
    assert (disc.centroid_dx_px, disc.centroid_dy_px) == pytest.approx((90.0 - 79.5, 50.0 - 59.5), abs=0.3)
    np.testing.assert_allclose(disc.contrast_dn, -9.0, atol=0.3)
    assert (
        imprint_disc(
            reference.astype(np.uint8), reference, contact_appearance(reference.astype(np.uint8), reference)
        )
        is None
    )


def test_still_difference_closes_the_dots() -> None:
    """A view whose only change is its dots moving by 3 px reads ~0 (the dots are closed), and a
    2 DN tint over the whole view reads 2 DN everywhere."""
    ref, _, _ = drawn_lattice((120, 160), (16.0, 14.0), 0.0, 2)
    closed_ref = dots_closed(ref, 5)
    moved = _shifted(ref, 3.0, 0.0)
    assert np.abs(still_difference(moved[None], closed_ref, 5)).max() < 0.5
    tinted = np.clip(ref.astype(np.int16) + 2, 0, 255).astype(np.uint8)
    assert still_difference(tinted[None], closed_ref, 5) == pytest.approx(2.0, abs=0.05)


def test_load_response_reads_a_pattern_that_follows_the_load(rng: np.random.Generator) -> None:
    """Views D_i = s_i + r_i P (s_i a scatter that ignores the load): the response is the mean
    |P| up to the chance level it takes off (the shuffled loads' mean |corr| with the true ones,
    about 0.13 for 40 trials), and 0 for P = 0 however large the scatter."""
    n = 40
    loads = rng.uniform(0.0, 12.0, n)
    pattern = rng.normal(0.0, 1.0, (8, 8, 3)).astype(np.float32)
    scatter = rng.normal(0.0, 2.0, (n, 8, 8, 3)).astype(np.float32)
    following = [scatter[i] * 0.05 + loads[i] * pattern for i in range(n)]
    response = load_response_dn_per_mm(following, loads)
    assert 0.75 * np.abs(pattern).mean() < response <= np.abs(pattern).mean()
    assert load_response_dn_per_mm(list(scatter), loads) == pytest.approx(0.0, abs=0.05)
    assert math.isnan(load_response_dn_per_mm(following[:2], loads[:2]))
    assert math.isnan(load_response_dn_per_mm(following, np.full(n, 3.0)))
    with pytest.raises(InputError, match="one load per"):
        load_response_dn_per_mm(following, loads[:-1])


def test_load_figures_are_taken_within_each_block(rng: np.random.Generator) -> None:
    """Two blocks of one material recorded apart: block B at larger loads and with a stronger
    view (another start width) than block A, neither view following the load within its
    block. Pooled, the load response and the area's correlation read the blocks' difference as a
    load's; within the blocks (``groups``) they read none, and a pattern that does follow the load
    in each block is still found (the response within the blocks is its mean |P|)."""
    n = 30
    loads = np.concatenate([rng.uniform(2.0, 6.0, n), rng.uniform(6.0, 11.0, n)])
    blocks = ["A"] * n + ["B"] * n
    pattern = rng.normal(0.0, 1.0, (8, 8, 3)).astype(np.float32)
    offset = np.where(np.asarray(blocks) == "B", 1.0, 0.0)
    scatter = rng.normal(0.0, 0.2, (2 * n, 8, 8, 3)).astype(np.float32)
    apart = [scatter[i] + 5.0 * offset[i] * pattern for i in range(2 * n)]
    assert load_response_dn_per_mm(apart, loads) > 0.5 * np.abs(pattern).mean()
    assert load_response_dn_per_mm(apart, loads, groups=blocks) == pytest.approx(0.0, abs=0.05)
    following = [apart[i] + loads[i] * pattern for i in range(2 * n)]
    within = load_response_dn_per_mm(following, loads, groups=blocks)
    assert 0.75 * np.abs(pattern).mean() < within <= 1.05 * np.abs(pattern).mean()
    areas = 0.01 + 0.03 * offset + rng.normal(0.0, 0.002, 2 * n)
    assert within_group_correlation(areas, loads) > 0.7
    assert abs(within_group_correlation(areas, loads, blocks)) < 0.3
    # the correlation within the groups is Pearson's of the group-centred values
    growing = areas + 0.004 * loads
    va = growing - np.where(offset > 0, growing[n:].mean(), growing[:n].mean())
    ra = loads - np.where(offset > 0, loads[n:].mean(), loads[:n].mean())
    assert within_group_correlation(growing, loads, blocks) == pytest.approx(np.corrcoef(va, ra)[0, 1])
    assert math.isnan(within_group_correlation(areas[:3], loads[:3]))
    with pytest.raises(InputError, match="one group per trial"):
        load_response_dn_per_mm(apart, loads, groups=blocks[:-1])


def test_the_still_imprint_area_counts_the_imprint_not_the_whole_views_tint() -> None:
    """``still_imprint_area``: a uniform tint of the whole view is no imprint; a disc 12 DN
    brighter over 10 % of the view covers about 10 % of it, with the dots closed."""
    ref = np.full((64, 64, 3), 100, np.uint8)
    closed = dots_closed(ref.astype(np.float32), 5)
    tinted = np.full((1, 64, 64, 3), 110, np.uint8)
    assert still_imprint_area(tinted, closed, 5) == 0.0
    yy, xx = np.mgrid[:64, :64]
    disc = (yy - 32) ** 2 + (xx - 32) ** 2 <= (0.10 * 64 * 64 / math.pi)
    frame = ref.copy()
    frame[disc] += 12
    assert still_imprint_area(frame[None], closed, 5) == pytest.approx(disc.mean(), abs=0.015)


def _blob_view(ref: np.ndarray, centre: tuple[float, float], tint: tuple[float, float, float]) -> np.ndarray:
    """``ref`` with a smooth round tint (DN per channel, either sign) of 18 px radius about
    ``centre`` (x, y px, fractional), plus a 4 DN darkening of the whole view."""
    h, w = ref.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    r = np.hypot(xs - centre[0], ys - centre[1])
    weight = 1.0 / (1.0 + np.exp((r - 18.0) / 2.0))
    view = ref.astype(np.float32) - 4.0 + weight[..., None] * np.asarray(tint, dtype=np.float32)
    return np.clip(np.rint(view), 0, 255).astype(np.uint8)


def test_the_footprint_is_where_the_contact_shows_whatever_its_colour() -> None:
    """A tint of opposite signs per channel at one place gives the same footprint as its negative,
    peaked there; the whole view's darkening and the dots read ~0 beside it."""
    ref, _, _ = drawn_lattice((160, 200), (16.0, 14.0), 0.0, 2)
    closed_ref = dots_closed(ref, 5)
    plus = still_footprint(_blob_view(ref, (120.0, 60.0), (12.0, -8.0, 6.0))[None], closed_ref, 5)
    minus = still_footprint(_blob_view(ref, (120.0, 60.0), (-12.0, 8.0, -6.0))[None], closed_ref, 5)
    assert plus.shape == (80, 100)
    np.testing.assert_allclose(plus, minus, atol=1.5)
    iy, ix = np.unravel_index(int(np.argmax(plus)), plus.shape)
    assert (ix, iy) == (pytest.approx(60, abs=2), pytest.approx(30, abs=2))
    assert plus[iy, ix] > 20.0 and np.median(plus) < 1.0


def test_footprint_shift_recovers_a_known_shift_whatever_the_strength() -> None:
    """Footprints of blobs 7.3 px right and 4.6 px up of each other: the shift that lays the
    moved one on the target is (+7.3, -4.6) px to within 1 px, whatever the moved one's colour
    and strength (match ~1); its negative the other way; no shift against itself; a flat map,
    or a shift beyond the search, gives NaN; maps of two sizes are refused."""
    ref, _, _ = drawn_lattice((160, 200), (16.0, 14.0), 0.0, 2)
    closed_ref = dots_closed(ref, 5)
    target = still_footprint(_blob_view(ref, (107.3, 75.4), (10.0, -6.0, 4.0))[None], closed_ref, 5)
    moved = still_footprint(_blob_view(ref, (100.0, 80.0), (-3.0, 2.0, -1.5))[None], closed_ref, 5)
    shift = footprint_shift_px(target, moved, 30.0)
    assert (shift.dx_px, shift.dy_px) == (pytest.approx(7.3, abs=1.0), pytest.approx(-4.6, abs=1.0))
    assert shift.match > 0.95
    back = footprint_shift_px(moved, target, 30.0)
    assert (back.dx_px, back.dy_px) == (pytest.approx(-7.3, abs=1.0), pytest.approx(4.6, abs=1.0))
    same = footprint_shift_px(target, target, 30.0)
    assert (same.dx_px, same.dy_px) == (pytest.approx(0.0, abs=0.2), pytest.approx(0.0, abs=0.2))
    assert same.match == pytest.approx(1.0)
    assert math.isnan(footprint_shift_px(target, np.zeros_like(target), 30.0).dx_px)
    # farther than the search reaches along x: the best lies at its end, so x is not pinned down
    far = footprint_shift_px(target, moved, 4.0)
    assert math.isnan(far.dx_px) and math.isnan(far.dy_px)
    with pytest.raises(InputError, match="one shape"):
        footprint_shift_px(target, target[:-2], 30.0)
