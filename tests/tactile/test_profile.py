"""Sensor profiles: files, and the example-based frames of SimulatedGelSight on them."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from letac.collect.calibrate import jpeg_quality_of
from letac.errors import ConfigError
from letac.tactile.render import BackgroundBank, SensorProfile, SimulatedGelSight, load_profile, save_profile
from letac.tactile.render.profile import bank_path
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec

_H, _W = 96, 128


def _dotted_frame(rng: np.random.Generator) -> np.ndarray:
    """A gel-coloured frame with a lattice of dark dots and noise (stands in for a real one)."""
    img = np.full((_H, _W, 3), (140, 144, 70), dtype=np.float32)
    for y in range(6, _H, 12):
        for x in range(6, _W, 12):
            cv2.circle(img, (x, y), 2, (30, 34, 10), -1)
    img += rng.normal(0.0, 1.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _bank(recordings: int = 3, frames: int = 4) -> BackgroundBank:
    rng = np.random.default_rng(0)
    encoded, group = [], []
    for g in range(recordings):
        for _ in range(frames):
            ok, data = cv2.imencode(".png", cv2.cvtColor(_dotted_frame(rng), cv2.COLOR_RGB2BGR))
            assert ok
            encoded.append(data.tobytes())
            group.append(g)
    return BackgroundBank.from_jpeg(encoded, group)


#: A 6 mm sphere pressed 0.4 mm into the gel (a rigid contact well inside the view).
_SPHERE = ContactPatch(
    surface=SurfaceSpec(SurfaceKind.SPHERE, radius_mm=6.0), gel_depth_mm=0.4, squeeze_mm=0.4, conformity=0.0
)


def _profile(**changes: object) -> SensorProfile:
    base = SensorProfile(
        name="test", source="drawn", height_px=_H, width_px=_W, mm_per_px=0.063, mm_per_px_y=0.063
    )
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


def test_profile_and_bank_round_trip_exactly(tmp_path: Path) -> None:
    profile, bank = (
        _profile(
            marker_gain=0.5,
            jpeg_quality=90,
            measured={"x": 1.5},
            colour_response_dn=((107.5, 62.0), (31.0, -30.0), (-114.0, -4.0)),
            press_darkening_dn_per_mm=(-9.8, -25.5, -12.9),
        ),
        _bank(),
    )
    path = tmp_path / "mine.toml"
    save_profile(path, profile, bank)
    assert bank_path(path).is_file()
    loaded, loaded_bank = load_profile(path)
    assert loaded == profile
    np.testing.assert_array_equal(loaded_bank.frames, bank.frames)
    np.testing.assert_array_equal(loaded_bank.group, bank.group)


def test_profile_errors_name_the_fix(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="letac sensor calibrate"):
        load_profile(tmp_path / "none.toml")
    save_profile(tmp_path / "p.toml", _profile(), _bank())
    bank_path(tmp_path / "p.toml").unlink()
    with pytest.raises(ConfigError, match="no background bank"):
        load_profile(tmp_path / "p.toml")
    with pytest.raises(ConfigError, match="marker_gain"):
        _profile(marker_gain=-1.0)


def test_no_contact_frames_are_the_recordings_own_frames() -> None:
    bank = _bank()
    sensor = SimulatedGelSight(profile=(_profile(), bank), recording=1)
    frames = bank.frames[bank.groups[1]]
    for seq in range(6):
        np.testing.assert_array_equal(sensor.render(None, seq=seq).image, frames[seq % len(frames)])
    other = sensor.with_recording(2)
    np.testing.assert_array_equal(other.reference_frame().image, bank.frames[bank.groups[2][0]])


def test_the_gel_motion_moves_the_real_dots() -> None:
    # a wide flat press sheared by 0.378 mm along x: inside the stick zone the surface, and so
    # the background's dots, move by shear / pitch = 6 px (no shading, darkening or JPEG here)
    bank = _bank(recordings=1, frames=1)
    profile = _profile(shading_gain=(0.0, 0.0, 0.0))
    sensor = SimulatedGelSight(profile=(profile, bank))
    patch = ContactPatch(
        surface=SurfaceSpec(SurfaceKind.FLAT, size_mm=(40.0, 40.0)),
        gel_depth_mm=0.05,
        squeeze_mm=0.05,
        conformity=0.0,
        shear_mm=(0.378, 0.0),
        stick_ratio=1.0,
    )
    field = sensor.renderer.marker_field_px(patch)
    centre = field[field.shape[0] // 2, field.shape[1] // 2]
    assert centre[0] == pytest.approx(6.0, abs=0.6)  # shear plus a little bulge
    image = sensor.render(patch, seq=0).image.astype(np.float32)
    background = bank.frames[0].astype(np.float32)
    dx = round(float(centre[0]))
    inner = (slice(30, 66), slice(40, 88))
    shifted = np.roll(background, dx, axis=1)
    moved = np.abs(image[inner] - shifted[inner]).mean()
    still = np.abs(image[inner] - background[inner]).mean()
    assert moved < 0.35 * still


def test_darkening_and_shading_follow_the_profile() -> None:
    bank = _bank(recordings=1, frames=1)
    patch = _SPHERE
    plain = SimulatedGelSight(profile=(_profile(shading_gain=(0.0, 0.0, 0.0), marker_gain=0.0), bank))
    np.testing.assert_array_equal(plain.render(patch).image, bank.frames[0])
    profile = _profile(
        shading_gain=(0.0, 0.0, 0.0), marker_gain=0.0, darkening_dn=(10.0, 10.0, 0.0), darkening_gap_mm=0.1
    )
    dark = SimulatedGelSight(profile=(profile, bank))
    change = dark.render(patch).image.astype(np.float32) - bank.frames[0].astype(np.float32)
    # uniform over the view, in proportion to the cover (the covered share over A_sat), per channel
    cover = dark.cover(patch)
    covered = dark.renderer.covered_fraction(patch, profile.darkening_gap_mm)
    assert cover == pytest.approx(min(covered / profile.darkening_cover_fraction, 1.0))
    assert 0.05 < cover < 1.0
    for corner in (change[:8, :8], change[-8:, -8:]):
        assert float(corner[..., 0].mean()) == pytest.approx(-10.0 * cover, abs=0.6)
        assert abs(float(corner[..., 2].mean())) < 0.6
    wide = dataclasses.replace(patch, surface=SurfaceSpec(SurfaceKind.FLAT, size_mm=(40.0, 40.0)))
    assert dark.cover(wide) == 1.0
    assert dark.cover(None) == 0.0
    shaded = SimulatedGelSight(profile=(_profile(marker_gain=0.0), bank))
    assert np.abs(shaded.render(patch).image.astype(np.float32) - bank.frames[0]).max() > 10.0


def test_the_covered_share_of_the_view_is_the_closed_forms() -> None:
    """The object covers the view where it lies within the gap of the gel: a sphere of radius R
    pressed delta in, within g, covers the disc r^2 = 2 R (delta + g) - (delta + g)^2 (its exact
    circular section); a face wider than the view on a dome of radius R_d the disc
    r^2 = 2 R_d (delta + g); either as a share of the view's 6.05 x 8.06 mm."""
    sensor = SimulatedGelSight(profile=(_profile(), _bank(recordings=1, frames=1)))
    view_mm2 = (_H * 0.063) * (_W * 0.063)
    sphere = ContactPatch(
        surface=SurfaceSpec(SurfaceKind.SPHERE, radius_mm=6.0),
        gel_depth_mm=0.3,
        squeeze_mm=0.4,
        conformity=0.0,
    )
    for gap in (0.0, 0.1, 0.4):
        reach = 0.4 + gap
        expected = math.pi * (2.0 * 6.0 * reach - reach * reach) / view_mm2
        assert sensor.renderer.covered_fraction(sphere, gap) == pytest.approx(expected, rel=0.06)
    face = ContactPatch(
        surface=SurfaceSpec(SurfaceKind.FLAT, size_mm=(40.0, 40.0)),
        gel_depth_mm=0.05,
        squeeze_mm=0.05,
        conformity=0.0,
        gel_dome_radius_mm=20.0,
    )
    expected = math.pi * 2.0 * 20.0 * (0.05 + 0.1) / view_mm2
    assert sensor.renderer.covered_fraction(face, 0.1) == pytest.approx(expected, rel=0.06)
    assert sensor.renderer.covered_fraction(face, 2.0) == 1.0  # the whole view within 2 mm
    assert sensor.renderer.covered_fraction(None, 1.0) == 0.0


def test_a_profile_of_the_old_darkening_rule_names_the_fix(tmp_path: Path) -> None:
    save_profile(tmp_path / "old.toml", _profile(), _bank())
    text = (tmp_path / "old.toml").read_text().replace("darkening_gap_mm = 1.0", "darkening_depth_mm = 0.01")
    (tmp_path / "old.toml").write_text(text)
    with pytest.raises(ConfigError, match="darkening_gap_mm"):
        load_profile(tmp_path / "old.toml")


def test_stream_gives_the_same_frames_as_render() -> None:
    bank = _bank()
    sensor = SimulatedGelSight(profile=(_profile(), bank))
    stream = sensor.stream()
    patch = ContactPatch(
        surface=SurfaceSpec(SurfaceKind.SPHERE, radius_mm=6.0),
        gel_depth_mm=0.3,
        squeeze_mm=0.3,
        conformity=0.0,
        shear_mm=(0.1, 0.05),
        stick_ratio=0.7,
    )
    for seq in range(3):
        a = stream.render(patch, seq=seq).image.astype(np.int16)
        b = sensor.render(patch, seq=seq).image.astype(np.int16)
        assert int(np.abs(a - b).max()) <= 1


def test_jpeg_quality_is_read_from_the_quantisation_table(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    img = _dotted_frame(rng)
    for quality in (60, 80, 95):
        path = tmp_path / f"q{quality}.jpg"
        ok, data = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
        assert ok
        path.write_bytes(data.tobytes())
        assert jpeg_quality_of(path) == quality
    png = tmp_path / "f.png"
    cv2.imwrite(str(png), img)
    assert jpeg_quality_of(png) == 0


def test_a_renderer_of_another_size_is_refused() -> None:
    from letac.tactile.render import GelSightRenderer

    with pytest.raises(ConfigError, match="profile_render_config"):
        SimulatedGelSight(profile=(_profile(), _bank()), renderer=GelSightRenderer())


def test_the_objects_reflectance_scales_the_darkening_per_channel() -> None:
    """D = k_d (1 - rho) cover: a black object darkens by k_d cover, one that returns half the
    light by half of it, one as bright as the coating not at all (per channel)."""
    bank = _bank(recordings=1, frames=1)
    profile = _profile(shading_gain=(0.0, 0.0, 0.0), marker_gain=0.0, darkening_dn=(12.0, 12.0, 12.0))
    sensor = SimulatedGelSight(profile=(profile, bank))
    base = SurfaceSpec(SurfaceKind.SPHERE, radius_mm=6.0)
    patch = ContactPatch(surface=base, gel_depth_mm=0.4, squeeze_mm=0.4, conformity=0.0)
    cover = sensor.cover(patch)
    tinted = dataclasses.replace(patch, surface=dataclasses.replace(base, reflectance_rgb=(0.5, 1.0, 0.0)))
    change = sensor.render(tinted).image.astype(np.float32) - bank.frames[0].astype(np.float32)
    corner = change[:8, :8].reshape(-1, 3).mean(axis=0)
    assert corner == pytest.approx([-6.0 * cover, 0.0, -12.0 * cover], abs=0.6)


def test_a_profile_with_a_dome_gives_the_mechanics_a_domed_gel() -> None:
    flat, domed = _profile(), _profile(gel_dome_radius_mm=20.0)
    assert flat.gel.dome_radius_mm == float("inf")
    assert domed.gel.dome_radius_mm == 20.0
    assert SimulatedGelSight(profile=(domed, _bank(1, 1))).gel.dome_radius_mm == 20.0
    with pytest.raises(ConfigError, match="gel_dome_radius_mm"):
        _profile(gel_dome_radius_mm=0.5)


def test_the_pressed_coating_darkens_by_the_dent() -> None:
    """With the shading, markers and view darkening off, a profile's press darkening changes each
    pixel by k_p times the gel's dent there (the renderer's ``dent_map_mm``, itself the truth's
    depth where pressed in); none outside the dent, none without contact; a bad k_p names it."""
    bank = _bank(recordings=1, frames=1)
    patch = _SPHERE
    k_p = (-30.0, -60.0, 0.0)
    sensor = SimulatedGelSight(
        profile=(_profile(shading_gain=(0.0, 0.0, 0.0), marker_gain=0.0, press_darkening_dn_per_mm=k_p), bank)
    )
    dent = sensor.renderer.dent_map_mm(patch)
    truth = sensor.renderer.render(patch).truth
    assert truth is not None
    # the same depth (clipped before or after the upsampling: within 0.01 mm at the rim)
    np.testing.assert_allclose(dent, np.maximum(truth.depth_mm, 0.0), atol=0.01)
    change = sensor.render(patch).image.astype(np.float32) - bank.frames[0].astype(np.float32)
    for c in range(3):
        np.testing.assert_allclose(change[..., c], np.clip(k_p[c] * dent, -255, 255), atol=0.51 + 1e-3)
    assert float(dent.max()) == pytest.approx(0.4, rel=0.05)
    assert not sensor.renderer.dent_map_mm(None).any()
    with pytest.raises(ConfigError, match="press_darkening_dn_per_mm"):
        _profile(press_darkening_dn_per_mm=(0.0, float("nan"), 0.0))


def test_a_near_object_darkens_the_view_by_its_cover_and_moves_nothing() -> None:
    """A near patch (off the gel by g = -squeeze_mm, no dent) covers what lies within the
    profile's gap g_d less g: a face wider than the view on a dome of radius R_d covers the disc
    r^2 = 2 R_d (g_d - g), the same disc as a touching face at the approach 0 with the gap g_d - g
    (continuity at the touch); the view darkens by that cover and nothing else (no marker moves:
    with the darkening off the frame is the bank frame exactly); past the gap nothing changes."""
    bank = _bank(recordings=1, frames=1)
    profile = _profile(
        shading_gain=(0.0, 0.0, 0.0), darkening_dn=(10.0, 10.0, 0.0), darkening_gap_mm=0.2, jpeg_quality=0
    )
    sensor = SimulatedGelSight(profile=(profile, bank))
    view_mm2 = (_H * 0.063) * (_W * 0.063)
    face = SurfaceSpec(SurfaceKind.FLAT, size_mm=(40.0, 40.0))

    def near(gap_mm: float) -> ContactPatch:
        return ContactPatch(
            surface=face, gel_depth_mm=0.0, squeeze_mm=-gap_mm, conformity=0.0, gel_dome_radius_mm=20.0
        )

    for gap in (0.0, 0.05, 0.1):
        expected = math.pi * 2.0 * 20.0 * (0.2 - gap) / view_mm2
        assert sensor.renderer.covered_fraction(near(gap), 0.2) == pytest.approx(expected, rel=0.06)
        assert sensor.renderer.covered_fraction(near(gap), 0.2) == pytest.approx(
            sensor.renderer.covered_fraction(dataclasses.replace(near(0.0), squeeze_mm=0.0), 0.2 - gap),
            rel=1e-6,
        )
        assert sensor.renderer.near(near(gap)) and not sensor.renderer.dents(near(gap))
    cover = sensor.cover(near(0.05))
    assert 0.05 < cover < 1.0
    change = sensor.render(near(0.05)).image.astype(np.float32) - bank.frames[0].astype(np.float32)
    for channel, dn in enumerate((10.0, 10.0, 0.0)):
        assert float(change[..., channel].mean()) == pytest.approx(-dn * cover, abs=0.6)
    assert float(np.ptp(change[..., 0])) <= 1.0  # a uniform darkening: no dot moved, no shading
    np.testing.assert_array_equal(sensor.render(near(0.3)).image, bank.frames[0])  # beyond the gap
    plain = SimulatedGelSight(profile=(dataclasses.replace(profile, darkening_dn=(0.0, 0.0, 0.0)), bank))
    np.testing.assert_array_equal(plain.render(near(0.05)).image, bank.frames[0])
    assert not sensor.renderer.near(dataclasses.replace(near(0.0), squeeze_mm=-5.5))  # too far to be near
