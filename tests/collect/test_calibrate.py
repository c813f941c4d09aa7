"""Sensor calibration: the shipped profile, the fit's no-contact part on the real frames, the CLI's
refusals, and collections on a profile."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from letac.collect.calibrate import CalibrationOptions, calibrate_profile
from letac.collect.config import CollectionConfig, ProtocolConfig
from letac.collect.runner import collect_dataset
from letac.datasets import open_dataset
from letac.sensor.compare import MaterialFigures, SideMeasurement
from letac.tactile.render import load_profile
from letac.tactile.render.profile import default_profile_path


def test_the_shipped_profile_loads_and_matches_the_authors_frames() -> None:
    profile, bank = load_profile(None)
    assert default_profile_path().is_file()
    assert (profile.height_px, profile.width_px) == (224, 224)
    assert bank.frames.shape[1:] == (224, 224, 3)
    assert len(bank.groups) >= 8 and all(len(g) == 10 for g in bank.groups)
    # the Mini's 1.42 mm marker pitch over the lattice's 21.3 px columns; square pixels, as the
    # round imprints of the authors' domed pad say (the rows are 15.9 px apart: a 1.06 mm pitch)
    assert profile.mm_per_px == pytest.approx(1.42 / 21.3, rel=0.01)
    assert profile.mm_per_px_y == profile.mm_per_px
    # the pad is domed and bears contacts as an incompressible layer (the fit kept those of its
    # candidates), and its unloaded trials fitted the gel's bulge
    assert profile.gel_dome_radius_mm is not None and 20.0 <= profile.gel_dome_radius_mm <= 60.0
    assert profile.gel.dome_radius_mm == profile.gel_dome_radius_mm
    assert profile.gel_layer == "incompressible" and profile.gel.incompressible
    assert profile.render_overrides["bulge_gain_mm"] > 0.0
    assert profile.jpeg_quality == 95
    assert profile.measured["lattice_cols"] == 10 and profile.measured["lattice_rows"] == 14


def test_a_profile_names_its_pads_layer() -> None:
    from letac.errors import ConfigError
    from letac.physics.contact import GelSpec
    from letac.tactile.render.profile import SensorProfile

    def profile(**kw: Any) -> SensorProfile:
        return SensorProfile(
            name="p", source="s", height_px=224, width_px=224, mm_per_px=0.07, mm_per_px_y=0.07, **kw
        )

    assert profile().gel == GelSpec()
    assert profile(gel_dome_radius_mm=60.0, gel_layer="incompressible").gel == GelSpec(
        dome_radius_mm=60.0, layer="incompressible"
    )
    with pytest.raises(ConfigError, match="gel_layer"):
        profile(gel_layer="rubber")


@pytest.mark.shared
def test_no_contact_part_of_the_fit_on_the_real_frames(real_dev_dir: Path) -> None:
    result = calibrate_profile(
        real_dev_dir, "dev", CalibrationOptions(recordings=3, iterations=0, measure_trials_per_material=2)
    )
    p = result.profile
    assert len(result.bank.groups) == 3
    assert p.jpeg_quality == 95
    assert (p.measured["lattice_cols"], p.measured["lattice_rows"]) == (10, 14)
    # the figures of the real frames: noise 1.4 / 1.2 / 1.8 DN (std of frame differences)
    noise = [p.measured[f"noise_diff_std_{c}_dn"] for c in "rgb"]
    assert noise == pytest.approx([1.4, 1.2, 1.8], abs=0.15)
    # the darkening starts at the real frames' brightness change in contact (R and G 8-14 DN)
    assert 6.0 < p.darkening_dn[0] < 16.0 and 6.0 < p.darkening_dn[1] < 16.0
    assert p.marker_gain == 1.0 and p.shading_gain == (1.0, 1.0, 1.0)


def test_calibrate_refuses_to_overwrite_and_wants_a_toml(
    tmp_path: Path, letac_cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    existing = tmp_path / "mine.toml"
    existing.write_text("# a user's file\n")
    assert letac_cli(["sensor", "calibrate", "--data", str(tmp_path), "--out", str(existing)]) == 2
    assert "--force" in capsys.readouterr().err
    assert existing.read_text() == "# a user's file\n"
    assert letac_cli(["sensor", "calibrate", "--data", str(tmp_path), "--out", str(tmp_path / "p.json")]) == 2
    assert ".toml" in capsys.readouterr().err


def test_a_collection_on_the_shipped_profile(tmp_path: Path) -> None:
    config = CollectionConfig(
        objects=("rigid_block",),
        trials_per_object=1,
        sensor_profile="default",
        protocol=ProtocolConfig(empty_trial_fraction=1.0),
    )
    collect_dataset(config, tmp_path / "store", workers=1)
    dataset = open_dataset(tmp_path / "store")
    assert dataset.image_shape == (224, 224)
    _, bank = load_profile(None)
    empty = [i for i, r in enumerate(dataset.records) if r.label_kind == "empty"]
    assert empty, "the protocol adds no-contact trials"
    # a no-contact frame is one of the bank's real frames, untouched
    frame = dataset.image(empty[0])
    assert any(np.array_equal(frame, b) for b in bank.frames)


def _side(figures: dict[str, MaterialFigures]) -> SideMeasurement:
    return SideMeasurement(
        path="x", format="letac", image_shape=(224, 224), lattice=None, noise=None,
        materials=figures, examples={}, sensors=1,
    )  # fmt: skip


def test_the_colour_response_and_the_press_darkening_are_fitted_on_the_rigid_block() -> None:
    """The colour response starts from the real rigid imprint's slopes times R_d / pitch (a flat
    face flattens the dome, whose slope (x, y) / R_d is known there) and moves by a Newton step
    on the slopes' difference; the press darkening moves by the contrast's difference over the
    assumed mean dent; the shading gain stays 1; a flat pad or a side without the rigid block's
    figures leaves both alone."""
    from letac.collect.calibrate import PRESS_SENSITIVITY_MM, initial_colour_response, updated_gains

    slopes = np.array([[0.16, 0.09], [0.02, -0.06], [-0.22, -0.01]])

    def fig(a: np.ndarray, contrast: tuple[float, float, float]) -> MaterialFigures:
        return MaterialFigures(
            marker_shift_px=1.0, imprint_area_fraction=0.05, brightness_change_dn=(-10.0, -12.0, -8.0),
            shading_dn_per_px=tuple(a.reshape(-1)), imprint_contrast_dn=contrast,
        )  # fmt: skip

    profile, _ = load_profile(None)
    domed = dataclasses.replace(profile, gel_dome_radius_mm=45.0, mm_per_px=0.0667, mm_per_px_y=0.0667)
    real = _side({"rigid": fig(slopes, (-5.0, -4.7, 0.5))})
    j0 = initial_colour_response(domed, real)
    assert j0 is not None
    np.testing.assert_allclose(j0, slopes * 45.0 / 0.0667)
    assert initial_colour_response(dataclasses.replace(domed, gel_dome_radius_mm=None), real) is None
    start = dataclasses.replace(
        domed,
        colour_response_dn=tuple(tuple(float(v) for v in row) for row in j0),  # type: ignore[arg-type]
        press_darkening_dn_per_mm=(0.0, 0.0, 0.0),
        shading_gain=(1.0, 1.0, 1.0),
    )
    sim = _side({"rigid": fig(0.8 * slopes, (-3.0, 1.3, 2.5))})
    fitted, record = updated_gains(start, real, sim)
    # the slope is linear in J: the step adds the missing 20 % of the slopes times R_d / pitch
    np.testing.assert_allclose(np.asarray(fitted.colour_response_dn), j0 + 0.2 * slopes * 45.0 / 0.0667)
    assert fitted.shading_gain == (1.0, 1.0, 1.0)
    assert fitted.press_darkening_dn_per_mm == pytest.approx(
        tuple(d / PRESS_SENSITIVITY_MM for d in (-2.0, -6.0, -2.0))
    )
    assert record["sim_imprint_contrast_dn"] == [-3.0, 1.3, 2.5]
    bare = _side({"gel": fig(slopes, (-1.0, -1.0, -1.0))})
    same, _ = updated_gains(start, real, bare)
    assert same.colour_response_dn == start.colour_response_dn
    assert same.press_darkening_dn_per_mm == start.press_darkening_dn_per_mm


def test_a_round_of_the_gain_fit_moves_each_gain_by_its_ratio() -> None:
    """One round (``updated_gains``): with trials with and without a load on both sides, the
    marker gain follows the loaded trials' real/sim shift (geometric mean over the materials),
    the bulge the unloaded trials' over that (the marker gain scales both), the shading gain the
    square root of the areas' ratio; without the split, the marker gain follows the shift of
    all frames and the bulge stays."""
    from letac.collect.calibrate import updated_gains
    from letac.tactile.render import RenderConfig

    def fig(loaded: float, no_load: float, area: float) -> MaterialFigures:
        return MaterialFigures(
            marker_shift_px=loaded, marker_shift_loaded_px=loaded, marker_shift_no_load_px=no_load,
            imprint_area_fraction=area, brightness_change_dn=(-10.0, -12.0, -8.0),
        )  # fmt: skip

    real = _side({"rigid": fig(1.0, 0.4, 0.08), "gel": fig(2.0, 0.2, 0.02)})
    sim = _side({"rigid": fig(0.5, 0.1, 0.02), "gel": fig(0.5, 0.1, 0.02)})
    profile, _ = load_profile(None)
    start = dataclasses.replace(
        profile,
        marker_gain=1.0,
        shading_gain=(1.0, 1.0, 1.0),
        render_overrides={},
        colour_response_dn=None,
        press_darkening_dn_per_mm=(0.0, 0.0, 0.0),
    )
    fitted, record = updated_gains(start, real, sim)
    loaded_ratio = math.sqrt((1.0 / 0.5) * (2.0 / 0.5))  # geometric mean: 2.83
    no_load_ratio = math.sqrt((0.4 / 0.1) * (0.2 / 0.1))  # 2.83 as well
    area_ratio = math.sqrt((0.08 / 0.02) * (0.02 / 0.02))  # 2
    assert fitted.marker_gain == pytest.approx(loaded_ratio)
    assert fitted.render_overrides["bulge_gain_mm"] == pytest.approx(
        RenderConfig.bulge_gain_mm * no_load_ratio / loaded_ratio
    )
    assert fitted.shading_gain[0] == pytest.approx(math.sqrt(area_ratio))
    assert record["no_load_ratio"] == pytest.approx(no_load_ratio)
    # a side without the split (no trial without a load): all frames, the bulge left alone
    no_split = _side(
        {name: dataclasses.replace(f, marker_shift_no_load_px=math.nan) for name, f in sim.materials.items()}
    )
    fitted, record = updated_gains(start, real, no_split)
    assert "bulge_gain_mm" not in fitted.render_overrides and "no_load_ratio" not in record
    assert fitted.marker_gain == pytest.approx(loaded_ratio)
