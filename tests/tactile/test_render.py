"""Tests of the GelSight renderer: the ground truth it reports must agree with the image it draws."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from letac.bench.render import benchmark_patches, benchmark_render_fps
from letac.config import from_mapping
from letac.errors import ConfigError
from letac.tactile.render import GelSightRenderer, RenderConfig
from letac.types import ContactCompliance, ContactPatch, SurfaceKind, SurfaceSpec


@pytest.fixture(scope="module")
def renderer() -> GelSightRenderer:
    return GelSightRenderer()


def _sphere(radius_mm: float = 8.0, depth_mm: float = 0.5, **kw: object) -> ContactPatch:
    spec = SurfaceSpec(kind=SurfaceKind.SPHERE, radius_mm=radius_mm)
    return ContactPatch(surface=spec, gel_depth_mm=depth_mm, squeeze_mm=depth_mm, conformity=0.0, **kw)  # type: ignore[arg-type]


def _near_markers(
    shape: tuple[int, int], centres: list[NDArray[np.float32]], radius_px: float
) -> NDArray[np.bool_]:
    """Pixels within ``radius_px`` of any of the given marker centres."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    near = np.zeros(shape, dtype=bool)
    for pts in centres:
        for x, y in pts:
            x0, x1 = int(max(x - radius_px - 1, 0)), int(min(x + radius_px + 2, w))
            y0, y1 = int(max(y - radius_px - 1, 0)), int(min(y + radius_px + 2, h))
            sub = (xx[y0:y1, x0:x1] - x) ** 2 + (yy[y0:y1, x0:x1] - y) ** 2 <= radius_px**2
            near[y0:y1, x0:x1] |= sub
    return near


def _dark_centroid(
    image: NDArray[np.uint8], x: float, y: float, half: int = 6, plain: NDArray[np.uint8] | None = None
) -> tuple[float, float]:
    """Darkness-weighted centroid of the dot near (x, y), an independent marker tracker.

    Darkness is measured against ``plain`` (the same frame drawn without markers) when given,
    else against the bright level of the window.
    """
    gray = image.astype(np.float64).sum(axis=2)
    h, w = gray.shape
    x0, x1 = round(x) - half, round(x) + half + 1
    y0, y1 = round(y) - half, round(y) + half + 1
    win = gray[max(y0, 0) : min(y1, h), max(x0, 0) : min(x1, w)]
    if plain is not None:
        bright = plain.astype(np.float64).sum(axis=2)[max(y0, 0) : min(y1, h), max(x0, 0) : min(x1, w)]
    else:
        bright = np.full_like(win, np.percentile(win, 90))
    darkness = np.clip(bright - win, 0.0, None)
    darkness[darkness < 0.3 * darkness.max()] = 0.0
    yy, xx = np.mgrid[max(y0, 0) : min(y1, h), max(x0, 0) : min(x1, w)]
    total = darkness.sum()
    return float((darkness * xx).sum() / total), float((darkness * yy).sum() / total)


def test_default_geometry_and_marker_count(renderer: GelSightRenderer) -> None:
    frame = renderer.reference_frame()
    assert frame.image.shape == (240, 320, 3) and frame.image.dtype == np.uint8
    assert frame.truth is not None
    assert 120 <= renderer.marker_ref_px.shape[0] <= 160
    assert frame.truth.marker_visible.all()
    assert not frame.truth.contact_mask.any()
    assert float(np.abs(frame.truth.marker_disp_px).max()) == 0.0


def test_no_contact_equals_reference_up_to_noise(renderer: GelSightRenderer) -> None:
    ref = renderer.render(None, seq=5)
    again = renderer.render(None, seq=5)
    np.testing.assert_array_equal(ref.image, again.image)
    other = renderer.render(None, seq=6)
    diff = other.image.astype(np.float64) - ref.image.astype(np.float64)
    # two independent noise draws: difference std = sqrt(2) * noise_std (markers damp it a bit)
    std = float(diff.std())
    assert 0.8 * renderer.config.noise_std < std < 1.6 * renderer.config.noise_std
    assert abs(float(diff.mean())) < 0.2
    # a patch that does not touch the gel is no contact
    untouched = renderer.render(dataclasses.replace(_sphere(), gel_depth_mm=0.0, squeeze_mm=0.0), seq=5)
    np.testing.assert_array_equal(untouched.image, ref.image)


def test_noise_bank_is_white_and_independent_from_frame_to_frame(renderer: GelSightRenderer) -> None:
    # the bank's frames are windows of one draw: each must still be white noise of noise_std, and
    # a pixel's values in different frames must be uncorrelated
    n = renderer.config.noise_bank_size
    frames = [
        renderer._noise_up[k].astype(np.float64) - renderer._noise_down[k].astype(np.float64)
        for k in range(n)
    ]
    std = renderer.config.noise_std
    for noise in frames[:4]:
        assert abs(float(noise.std()) - std) < 0.05 * std
        assert abs(float(noise.mean())) < 0.02
        for axis in (0, 1):  # neighbouring pixels: no spatial correlation
            a = np.moveaxis(noise, axis, 0)
            assert abs(float(np.corrcoef(a[1:].ravel(), a[:-1].ravel())[0, 1])) < 0.01
    stack = np.stack(frames).reshape(n, -1)
    corr = np.corrcoef(stack)
    assert float(np.abs(corr[~np.eye(n, dtype=bool)]).max()) < 0.01
    # the whole bank holds under two frames of memory per sign, not N frames
    held = {id(f.base) for f in renderer._noise_up}
    assert len(held) == 1 and renderer._noise_up[0].base.nbytes < 2 * frames[0].size


def test_image_changes_only_where_the_gel_is_dented(renderer: GelSightRenderer) -> None:
    patch = _sphere(radius_mm=6.0, depth_mm=0.6)
    frame = renderer.render(patch, seq=3)
    ref = renderer.render(None, seq=3)
    truth = frame.truth
    assert truth is not None
    diff = np.abs(frame.image.astype(np.int16) - ref.image.astype(np.int16)).max(axis=2)
    near = _near_markers(diff.shape, [truth.marker_ref_px, truth.marker_px], radius_px=6.0)
    # undented: no indentation (nor ridge) anywhere within 3 px
    nearby_depth = cv2.dilate(np.abs(truth.depth_mm), np.ones((7, 7), np.uint8))
    flat_far = (nearby_depth < 1e-4) & ~near
    assert flat_far.sum() > 20000
    assert int(diff[flat_far].max()) <= 1  # same noise frame: identical outside the dent
    gy, gx = np.gradient(truth.depth_mm, renderer.config.mm_per_px)
    sloped = (np.hypot(gx, gy) > 0.15) & ~near
    assert sloped.sum() > 300
    assert float(diff[sloped].mean()) > 12.0
    # the contact mask is the region of the sphere cap: radius sqrt(2 R d - d^2)
    area_mm2 = truth.contact_mask.sum() * renderer.config.mm_per_px**2
    radius = np.sqrt(2 * 6.0 * 0.6 - 0.6**2)
    assert area_mm2 == pytest.approx(np.pi * radius**2, rel=0.05)
    assert float(truth.depth_mm.max()) == pytest.approx(0.6, abs=0.02)


def test_flat_press_over_the_whole_view_is_nearly_invisible(renderer: GelSightRenderer) -> None:
    # colour encodes slope, not depth: a uniform press shows (almost) nothing but marker motion
    spec = SurfaceSpec(kind=SurfaceKind.FLAT, size_mm=(60.0, 60.0), fillet_mm=2.0)
    patch = ContactPatch(surface=spec, gel_depth_mm=0.8, squeeze_mm=0.8, conformity=0.0)
    frame = renderer.render(patch, seq=2)
    ref = renderer.render(None, seq=2)
    assert frame.truth is not None and frame.truth.contact_mask.all()
    assert float(frame.truth.depth_mm.min()) == pytest.approx(0.8, abs=1e-4)
    diff = np.abs(frame.image.astype(np.int16) - ref.image.astype(np.int16)).max(axis=2)
    assert int(diff.max()) <= 1


def test_markers_are_dark_where_reported(renderer: GelSightRenderer) -> None:
    patch = _sphere(radius_mm=8.0, depth_mm=0.5, shear_mm=(0.25, -0.15), stick_ratio=0.6)
    frame = renderer.render(patch, seq=1)
    plain = GelSightRenderer(RenderConfig(marker_darkness=0.0)).render(patch, seq=1).image
    truth = frame.truth
    assert truth is not None
    errors = []
    for (x, y), visible in zip(truth.marker_px, truth.marker_visible, strict=True):
        if not visible or not (6 <= x < 314 and 6 <= y < 234):
            continue
        cx, cy = _dark_centroid(frame.image, float(x), float(y), plain=plain)
        errors.append(np.hypot(cx - x, cy - y))
    errors_arr = np.asarray(errors)
    assert errors_arr.size > 100
    assert float(np.median(errors_arr)) < 0.2
    assert float(errors_arr.max()) < 0.5
    # and the marker cores are much darker than the gel around them
    gray = frame.image.astype(np.float64).mean(axis=2)
    core = np.array([gray[round(y), round(x)] for x, y in truth.marker_px[truth.marker_visible]])
    assert float(np.median(core)) < 0.6 * float(np.median(gray))


def test_shear_moves_the_stick_zone_rigidly_and_the_rim_lags(renderer: GelSightRenderer) -> None:
    spec = SurfaceSpec(kind=SurfaceKind.BOX, size_mm=(12.0, 10.0), fillet_mm=1.0)
    base = ContactPatch(surface=spec, gel_depth_mm=0.4, squeeze_mm=0.4, conformity=0.0, stick_ratio=0.5)
    shear = (0.20, -0.12)
    still = renderer.render(base, seq=0).truth
    moved = renderer.render(dataclasses.replace(base, shear_mm=shear), seq=0).truth
    assert still is not None and moved is not None
    delta = moved.marker_px - still.marker_px
    expected = np.asarray(shear) / renderer.config.mm_per_px
    centre = np.array([159.5, 119.5])
    r_mm = (still.marker_ref_px - centre) * renderer.config.mm_per_px
    # stick zone: more than half the inscribed distance (5 mm) from the rim
    dist_to_rim = np.minimum(6.0 - np.abs(r_mm[:, 0]), 5.0 - np.abs(r_mm[:, 1]))
    stick = dist_to_rim > 2.8
    assert stick.sum() >= 4
    np.testing.assert_allclose(delta[stick], np.broadcast_to(expected, delta[stick].shape), atol=0.05)
    rim = (dist_to_rim > 0.0) & (dist_to_rim < 0.8)
    outside = dist_to_rim < -2.0
    assert rim.sum() > 4 and outside.sum() > 10
    along = delta @ (expected / np.linalg.norm(expected)) / np.linalg.norm(expected)
    assert np.all(along[rim] < 0.95) and np.all(along[rim] > 0.2)
    assert float(np.median(along[outside])) < float(np.median(along[rim]))
    # the lag disappears at full stick
    full = renderer.render(dataclasses.replace(base, shear_mm=shear, stick_ratio=1.0), seq=0).truth
    assert full is not None
    along_full = (full.marker_px - still.marker_px) @ expected / float(expected @ expected)
    np.testing.assert_allclose(along_full[dist_to_rim > 0.3], 1.0, atol=0.02)


def test_bulge_pushes_markers_outwards(renderer: GelSightRenderer) -> None:
    truth = renderer.render(_sphere(radius_mm=6.0, depth_mm=0.8), seq=0).truth
    assert truth is not None
    centre = np.array([159.5, 119.5])
    radial = truth.marker_ref_px - centre
    dist = np.linalg.norm(radial, axis=1)
    ring = (dist > 20) & (dist < 70)
    outward = np.sum(truth.marker_disp_px[ring] * radial[ring], axis=1) / dist[ring]
    assert np.all(outward > 0.0)
    assert float(outward.max()) > 0.5


def test_determinism_same_seq_same_image() -> None:
    a = GelSightRenderer(RenderConfig(noise_seed=3))
    b = GelSightRenderer(RenderConfig(noise_seed=3))
    for patch in benchmark_patches(6):
        fa, fb = a.render(patch, seq=11), b.render(patch, seq=11)
        np.testing.assert_array_equal(fa.image, fb.image)
        assert fa.truth is not None and fb.truth is not None
        np.testing.assert_array_equal(fa.truth.marker_px, fb.truth.marker_px)
        np.testing.assert_array_equal(fa.truth.depth_mm, fb.truth.depth_mm)
    c = GelSightRenderer(RenderConfig(noise_seed=4))
    assert not np.array_equal(c.render(None, seq=11).image, a.render(None, seq=11).image)


def test_224_frames() -> None:
    square = GelSightRenderer(RenderConfig(height_px=224, width_px=224))
    frame = square.render(_sphere(), seq=0)
    assert frame.image.shape == (224, 224, 3)
    assert frame.truth is not None and frame.truth.depth_mm.shape == (224, 224)
    dataset = GelSightRenderer(RenderConfig.letac_dataset_224())
    frame = dataset.render(_sphere(shear_mm=(0.1, 0.0)), seq=0)
    assert frame.image.shape == (224, 224, 3)
    assert frame.truth is not None
    assert frame.truth.contact_mask.shape == (224, 224)
    assert 130 <= dataset.marker_ref_px.shape[0] <= 150  # like the authors' frames (~140)
    # the dot is still found where the truth says it is, after the anisotropic resize
    x, y = frame.truth.marker_px[np.argmin(np.linalg.norm(frame.truth.marker_px - 112.0, axis=1))]
    cx, cy = _dark_centroid(frame.image, float(x), float(y), half=5)
    assert np.hypot(cx - x, cy - y) < 0.6


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("height_px", 0),
        ("mm_per_px", -0.1),
        ("noise_std", -1.0),
        ("light_gain", float("nan")),
        ("marker_darkness", 1.5),
        ("noise_bank_size", 0),
        ("optics_downsample", 4),
        ("background_rgb", (300.0, 0.0, 0.0)),
        ("colour_response_dn", ((1.0, 2.0), (3.0, float("nan")), (0.0, 0.0))),
        ("colour_response_dn", ((1.0, 2.0), (3.0, 5000.0), (0.0, 0.0))),
    ],
)
def test_bad_config_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=field):
        RenderConfig(**{field: value})  # type: ignore[arg-type]


def test_config_from_toml_mapping() -> None:
    cfg = from_mapping(RenderConfig, {"light_gain": 1.2, "marker_offset_px": [1.0, -2.0]}, "render")
    assert cfg.light_gain == 1.2 and cfg.marker_offset_px == (1.0, -2.0)
    with pytest.raises(ConfigError, match="nosie_std"):
        from_mapping(RenderConfig, {"nosie_std": 1.0}, "render")


def test_soft_objects_show_weaker_slopes_than_rigid_at_equal_force(renderer: GelSightRenderer) -> None:
    # Winkler gel: force ~ gel_depth x approach x pi R for a paraboloid; keep that product equal.
    spec = SurfaceSpec(kind=SurfaceKind.SPHERE, radius_mm=10.0)
    rigid = ContactPatch(surface=spec, gel_depth_mm=0.5, squeeze_mm=0.5, conformity=0.0, normal_force_n=8.0)
    soft = ContactPatch(surface=spec, gel_depth_mm=0.1, squeeze_mm=2.5, conformity=0.85, normal_force_n=8.0)
    ref = renderer.render(None, seq=0).image.astype(np.int16)
    results = []
    for patch in (rigid, soft):
        frame = renderer.render(patch, seq=0)
        assert frame.truth is not None
        gy, gx = np.gradient(frame.truth.depth_mm, renderer.config.mm_per_px)
        near = _near_markers(ref.shape[:2], [frame.truth.marker_ref_px, frame.truth.marker_px], 6.0)
        colour = np.abs(frame.image.astype(np.int16) - ref).max(axis=2)[~near]
        results.append((float(np.hypot(gx, gy).max()), float(np.percentile(colour, 99.5)), frame.truth))
    (slope_r, colour_r, truth_r), (slope_s, colour_s, truth_s) = results
    assert slope_s < 0.4 * slope_r
    assert colour_s < 0.5 * colour_r
    assert truth_s.contact_mask.sum() > 3 * truth_r.contact_mask.sum()  # wide, shallow dent
    assert truth_s.normal_force_n == truth_r.normal_force_n == 8.0


def test_textured_surface_moves_with_slip(renderer: GelSightRenderer) -> None:
    spec = SurfaceSpec(
        kind=SurfaceKind.FLAT,
        size_mm=(60.0, 60.0),
        texture_amplitude_mm=0.02,
        texture_wavelength_mm=1.2,
        texture_seed=7,
    )
    patch = ContactPatch(surface=spec, gel_depth_mm=0.3, squeeze_mm=0.3, conformity=0.0)
    a = renderer.render(patch, seq=0).truth
    b = renderer.render(dataclasses.replace(patch, slip_mm=(0.756, 0.0)), seq=0).truth
    assert a is not None and b is not None
    shift_px = 12  # 0.756 mm / 0.063 mm per px (a whole number of optics-grid pixels)
    np.testing.assert_allclose(
        b.depth_mm[40:200, 60 + shift_px : 260 + shift_px], a.depth_mm[40:200, 60:260], atol=2e-3
    )
    assert float(a.depth_mm.std()) > 0.003


def test_benchmark_function_runs() -> None:
    fps = benchmark_render_fps(n_frames=20, repeats=1)
    assert fps > 0.0


def test_texture_presses_in_with_the_load(renderer: GelSightRenderer) -> None:
    # a light press of a textured face touches only its highest asperities: the gel is dented by
    # the contact model's depth, never by the texture's whole height (0.0004 mm of gel depth
    # rendered as 0.47 mm over ~31,000 px before), and the touched area grows with the approach
    spec = SurfaceSpec(SurfaceKind.FLAT, texture_amplitude_mm=0.01, texture_wavelength_mm=1.0, texture_seed=3)
    areas = []
    for depth_mm in (0.0004, 0.01, 0.05):
        patch = ContactPatch(surface=spec, gel_depth_mm=depth_mm, squeeze_mm=depth_mm, conformity=0.0)
        truth = renderer.render(patch, seq=0).truth
        assert truth is not None
        # the skirt low-pass may only lower the contact's depth, the ridge rises outside it
        assert float(truth.depth_mm.max()) <= depth_mm * 1.01
        areas.append(int(np.count_nonzero(truth.contact_mask)))
    assert areas[0] < 0.01 * truth.contact_mask.size
    assert areas[0] < areas[1] < areas[2]


def test_a_flat_face_on_a_domed_pad_prints_the_domes_cap(renderer: GelSightRenderer) -> None:
    """A flat face pressed into a pad domed with radius R prints what a sphere of radius R prints
    on a flat pad (the gap is the sum of both surfaces' sags): the same contact disc and depth."""
    flat_face = SurfaceSpec(kind=SurfaceKind.FLAT, size_mm=(60.0, 60.0), fillet_mm=2.0)
    on_dome = ContactPatch(
        surface=flat_face, gel_depth_mm=0.4, squeeze_mm=0.4, conformity=0.0, gel_dome_radius_mm=15.0
    )
    dome = renderer.render(on_dome, seq=2).truth
    sphere = renderer.render(_sphere(radius_mm=15.0, depth_mm=0.4), seq=2).truth
    assert dome is not None and sphere is not None
    area_mm2 = dome.contact_mask.sum() * renderer.config.mm_per_px**2
    assert area_mm2 == pytest.approx(np.pi * (2 * 15.0 * 0.4), rel=0.05)
    assert int(np.count_nonzero(dome.contact_mask ^ sphere.contact_mask)) <= 0.03 * sphere.contact_mask.sum()
    assert np.abs(dome.depth_mm - sphere.depth_mm).max() < 0.01
    # the face's own edge bounds the print once the dome's cap outgrows it
    small = dataclasses.replace(on_dome, surface=dataclasses.replace(flat_face, size_mm=(4.0, 4.0)))
    edge = renderer.render(small, seq=2).truth
    assert edge is not None
    assert edge.contact_mask.sum() * renderer.config.mm_per_px**2 < 4.0 * 4.0 * 1.05


def _layer(object_modulus_mpa: float) -> ContactCompliance:
    """The shipped profile's pad (XP-565, 2.5 mm, bonded) under an object of that modulus."""
    return ContactCompliance(
        gel_modulus_mpa=0.9942,
        gel_poisson_ratio=0.49,
        gel_thickness_mm=2.5,
        object_modulus_mpa=object_modulus_mpa,
    )


def test_a_rigid_object_on_a_layer_dents_the_gel_as_its_share_does(renderer: GelSightRenderer) -> None:
    """Divided by wavelength, a rigid object's overlap is the gel's at every wavelength: the
    same dent, contact and image as the one-share path at a share of 1, also where the contact
    leaves the view (the division is made over the whole footprint)."""
    face = SurfaceSpec(kind=SurfaceKind.FLAT, size_mm=(16.0, 16.0), fillet_mm=4.0)
    for centre in ((0.0, 0.0), (6.5, -2.0)):
        plain = ContactPatch(
            surface=face,
            gel_depth_mm=0.3,
            squeeze_mm=0.3,
            conformity=0.0,
            gel_dome_radius_mm=45.0,
            center_mm=centre,
        )
        split = dataclasses.replace(plain, compliance=_layer(float("inf")), normal_force_n=3.0)
        a, b = renderer.render(plain, seq=1), renderer.render(split, seq=1)
        assert a.truth is not None and b.truth is not None
        # (away from the view's edge: the one-share skirt's and ridge's blurs meet its clipped box)
        inner = (slice(32, -32), slice(32, -32))
        assert np.abs(a.truth.depth_mm[inner] - b.truth.depth_mm[inner]).max() < 1e-3
        assert np.array_equal(a.truth.contact_mask, b.truth.contact_mask)
        if centre == (0.0, 0.0):  # (off the view, a marker's 1/8 px phase may flip at the edge)
            assert np.abs(a.image.astype(int) - b.image.astype(int)).max() <= 1


def test_a_soft_block_on_a_layer_leaves_its_rim_and_lifts_the_gel_round_it(
    renderer: GelSightRenderer,
) -> None:
    """Under a block as soft as the gel the layer takes a fraction of the overlap (none of its
    uniform part) and rises round the face by the volume it displaces: the dent's integral over
    the view nearly vanishes (what is left lies beyond the layer's thickness round the face),
    where the one-share dent only presses in; the interior is flatter than the rigid dome's cap."""
    face = SurfaceSpec(kind=SurfaceKind.FLAT, size_mm=(10.0, 10.0), fillet_mm=2.0)
    plain = ContactPatch(
        surface=face, gel_depth_mm=0.35, squeeze_mm=0.35, conformity=0.0, gel_dome_radius_mm=45.0
    )
    e_o = 0.9942 / (1.0 - 0.49**2)
    soft = dataclasses.replace(plain, compliance=_layer(e_o), normal_force_n=3.0)
    rigid_dent = renderer.dent_map_mm(plain)
    truth = renderer.render(soft).truth
    assert truth is not None
    dent = truth.depth_mm
    inside = truth.contact_mask
    assert 0.05 * rigid_dent.max() < dent.max() < 0.5 * rigid_dent.max()
    one_share = renderer.render(plain).truth
    assert one_share is not None
    assert abs(dent.sum()) < 0.15 * np.abs(dent).sum()
    assert one_share.depth_mm.sum() > 0.8 * np.abs(one_share.depth_mm).sum()
    assert dent[~inside].min() < one_share.depth_mm.min() < 0.0
    # across the face's flat part (6 mm) the dent falls less, for its depth, than the dome's cap
    h, w = dent.shape
    x_flat = round(3.0 / renderer.config.mm_per_px)

    def fall(d: np.ndarray) -> float:
        return float((d[h // 2, w // 2] - d[h // 2, w // 2 + x_flat]) / d[h // 2, w // 2])

    assert fall(dent) < 0.7 * fall(rigid_dent)


def test_the_lights_first_order_response_is_the_tables_slope() -> None:
    """``linear_colour_response`` is the shading table's derivative at zero slope (central
    differences on the table itself), for the synthetic ring and for a real sensor's J realised
    by :func:`channel_lights`, which gives back exactly that J (and one light per channel)."""
    from letac.tactile.render.optics import (
        DEFAULT_LIGHTS,
        LUT_SIZE,
        LUT_SLOPE_RANGE,
        channel_lights,
        linear_colour_response,
        shading_lut,
    )

    c = (LUT_SIZE - 1) // 2
    step = LUT_SLOPE_RANGE / c  # slope per table cell
    wanted = np.array([[107.6, 62.0], [31.0, -30.0], [-114.0, -4.0]])
    lights = channel_lights(wanted)
    np.testing.assert_allclose(linear_colour_response(lights), wanted, atol=1e-9)
    for i, light in enumerate(lights):
        assert [v > 0 for v in light.rgb_dn] == [j == i for j in range(3)]
    for ring in (DEFAULT_LIGHTS, lights):
        lut = shading_lut(1.0, 0.0, ring).astype(np.float64)
        np.testing.assert_allclose(lut[c, c], 0.0, atol=1e-4)  # a flat gel: no change
        d_x = (lut[c, c + 1] - lut[c, c - 1]) / (2 * step)
        d_y = (lut[c + 1, c] - lut[c - 1, c]) / (2 * step)
        np.testing.assert_allclose(
            np.stack([d_x, d_y], axis=1), linear_colour_response(ring), rtol=0.02, atol=0.5
        )
    with pytest.raises(ValueError, match="3, 2"):
        channel_lights(np.zeros((2, 2)))


def test_a_colour_response_sets_the_rendered_shading() -> None:
    """A renderer given J shades a shallow dome's cap by J times the slope to first order: the
    colour change along a row through the cap is J . grad z (finite differences of the truth's
    depth), per channel, and a zero response leaves the image as without contact."""
    wanted = ((60.0, 0.0), (0.0, 40.0), (-50.0, 30.0))
    base = dataclasses.replace(RenderConfig(), marker_darkness=0.0, noise_std=0.0, background_texture_dn=0.0)
    renderer = GelSightRenderer(dataclasses.replace(base, colour_response_dn=wanted))
    patch = ContactPatch(
        surface=SurfaceSpec(SurfaceKind.SPHERE, radius_mm=20.0),
        gel_depth_mm=0.15,
        squeeze_mm=0.15,
        conformity=0.0,
    )
    frame = renderer.render(patch)
    ref = renderer.reference_frame().image.astype(np.float64)
    change = frame.image.astype(np.float64) - ref
    assert frame.truth is not None
    z = -frame.truth.depth_mm.astype(np.float64)
    gy, gx = np.gradient(z, renderer.config.pitch_y_mm, renderer.config.mm_per_px)
    inside = frame.truth.contact_mask & (np.hypot(gx, gy) < 0.08)
    inside[:, :] &= cv2.erode(frame.truth.contact_mask.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(
        bool
    )
    assert inside.sum() > 500
    for ch in range(3):
        predicted = wanted[ch][0] * gx[inside] + wanted[ch][1] * gy[inside]
        slope, _ = np.polyfit(predicted, change[..., ch][inside], 1)
        assert slope == pytest.approx(1.0, abs=0.15)
    flat = GelSightRenderer(dataclasses.replace(base, colour_response_dn=((0.0, 0.0),) * 3))
    np.testing.assert_array_equal(flat.render(patch).image, flat.reference_frame().image)


def test_the_gel_fills_a_texture_as_the_mean_pressure_grows(renderer: GelSightRenderer) -> None:
    """A textured face at one approach touches more of its texture the harder it is pressed (the
    contact's mean pressure, Westergaard's phi), on the layered pad and on the Winkler bed alike:
    a light press its highest asperities only, a press beyond the full-contact pressure p* nearly
    the whole smooth footprint; without E* the peaks alone touch; the smooth face's print is the
    same whatever the force."""
    textured = SurfaceSpec(
        SurfaceKind.FLAT, size_mm=(30.0, 30.0), fillet_mm=1.0,
        texture_amplitude_mm=0.05, texture_wavelength_mm=2.0, texture_seed=5,
    )  # fmt: skip
    layer = _layer(50.0)
    e_star = 1.0 / ((1.0 - 0.49**2) / 0.9942 + 1.0 / 50.0)
    footprint_mm2 = np.pi * 2.0 * 45.0 * 0.05  # the dome's cap at the approach (1 RMS height)

    def contact_mask(
        surface: SurfaceSpec, force_n: float, pad: ContactCompliance | None, modulus: float
    ) -> NDArray[np.bool_]:
        patch = ContactPatch(
            surface=surface, gel_depth_mm=0.05, squeeze_mm=0.05, conformity=0.0, gel_dome_radius_mm=45.0,
            normal_force_n=force_n, compliance=pad, contact_modulus_mpa=modulus,
        )  # fmt: skip
        truth = renderer.render(patch, seq=0).truth
        assert truth is not None
        return truth.contact_mask

    px2 = renderer.config.mm_per_px**2
    for pad in (layer, None):
        # mean pressure 0.0004, 0.02 and 0.5 MPa; p* ~ 0.14 MPa
        areas = [float(contact_mask(textured, f, pad, e_star).sum()) * px2 for f in (0.005, 0.3, 7.0)]
        assert areas[0] < 0.15 * footprint_mm2
        assert areas[0] < areas[1] < areas[2]
        assert areas[2] > 0.9 * footprint_mm2
        assert float(contact_mask(textured, 7.0, pad, 0.0).sum()) * px2 < 0.15 * footprint_mm2
    smooth = dataclasses.replace(textured, texture_amplitude_mm=0.0)
    assert np.array_equal(
        contact_mask(smooth, 0.005, layer, e_star), contact_mask(smooth, 7.0, layer, e_star)
    )
