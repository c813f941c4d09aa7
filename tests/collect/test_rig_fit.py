"""``letac sensor fit-rig``: one round moves each block's placement by the closed forms of the
module docstring; the fit recovers the placement and rolling of a recording the simulator made."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from letac.collect.config import AUTHORS_PROTOCOL, CollectionConfig, RigConfig, RigOverride
from letac.collect.rig_fit import fit_rig, placement_update
from letac.sensor.compare import MaterialFigures, SideMeasurement


def _side(
    figures: dict[str, MaterialFigures], footprints: dict[str, NDArray[np.float32]] | None = None
) -> SideMeasurement:
    return SideMeasurement(
        path="x", format="letac", image_shape=(224, 224), lattice=None, noise=None,
        materials=figures, examples={}, sensors=1, footprints=footprints or {},
    )  # fmt: skip


def _footprint(x_px: float, y_px: float) -> NDArray[np.float32]:
    """A footprint (the 224 px frame's grid halved) of a round contact centred at (x, y) px."""
    ys, xs = np.mgrid[0:112, 0:112].astype(np.float32) * 2.0
    return (1.0 / (1.0 + np.exp((np.hypot(xs - x_px, ys - y_px) - 40.0) / 4.0))).astype(np.float32)


def _placed(rest: tuple[float, float], travel: tuple[float, float]) -> MaterialFigures:
    return MaterialFigures(
        imprint_rest_x_px=rest[0], imprint_rest_y_px=rest[1],
        imprint_travel_x_px_per_mm=travel[0], imprint_travel_y_px_per_mm=travel[1],
    )  # fmt: skip


def test_a_round_moves_the_centre_and_the_rolling_by_the_closed_forms() -> None:
    """c moves by (rest_real - rest_sim) p; k by (travel_real - travel_sim) p / (K cos theta),
    per block and axis (a half turn: cos = -1); a compliance the step would make negative stops
    at 0; a block only one side measured keeps its values; with pixels that are not square
    each axis uses its own pitch."""
    config = CollectionConfig(
        objects=("rigid_block", "gel_block"),
        protocol=dataclasses.replace(AUTHORS_PROTOCOL, impedance_stiffness_n_per_mm=0.5, per_object={}),
        rig=RigConfig(
            contact_centre_x_mm=(-1.0, 1.0),
            contact_centre_y_mm=(-1.5, 1.5),
            pad_rotation_deg=180.0,
            rolling_compliance_mm_per_n=(0.2, 0.1),
        ),
    )
    real = _side({"rigid": _placed((-20.0, -10.0), (-4.0, -3.0)), "gel": _placed((-5.0, 0.0), (0.0, 0.0))})
    sim = _side({"rigid": _placed((-10.0, -12.0), (-1.0, -1.0))})
    pitch = 0.0667
    fitted, record = placement_update(config, real, sim, (pitch, pitch))
    rigid = fitted.rig.per_object["rigid_block"]
    assert rigid.contact_centre_x_mm == pytest.approx((-1.0 - 10.0 * pitch, 1.0 - 10.0 * pitch))
    assert rigid.contact_centre_y_mm == pytest.approx((-1.5 + 2.0 * pitch, 1.5 + 2.0 * pitch))
    assert rigid.rolling_compliance_mm_per_n == pytest.approx(
        (0.2 + (-3.0) * pitch / (0.5 * -1.0), 0.1 + (-2.0) * pitch / (0.5 * -1.0))
    )
    assert "gel_block" not in fitted.rig.per_object and set(record) == {"rigid_block"}
    # a real travel smaller than the simulated one lowers the compliance, not below 0
    fast = _side({"rigid": _placed((-10.0, -12.0), (-30.0, -1.0))})
    slowed, _ = placement_update(
        config, _side({"rigid": _placed((-10.0, -12.0), (0.0, -1.0))}), fast, (pitch, pitch)
    )
    assert slowed.rig.per_object["rigid_block"].rolling_compliance_mm_per_n == (0.0, 0.1)
    # pixels that are not square: each axis moves by its own pitch
    tall, _ = placement_update(config, real, sim, (pitch, 2.0 * pitch))
    tall_rigid = tall.rig.per_object["rigid_block"]
    assert tall_rigid.contact_centre_x_mm == pytest.approx(rigid.contact_centre_x_mm)
    assert tall_rigid.contact_centre_y_mm == pytest.approx((-1.5 + 4.0 * pitch, 1.5 + 4.0 * pitch))
    assert tall_rigid.rolling_compliance_mm_per_n == pytest.approx(
        (rigid.rolling_compliance_mm_per_n[0], 0.1 + (-2.0) * 2.0 * pitch / (0.5 * -1.0))
    )


def test_a_round_places_the_block_by_its_footprint() -> None:
    """Where both sides have a footprint, the centre moves by the shift that lays the simulated
    one on the real one (here 12 px right and 6 px up) times the pitch, whatever the imprint
    centroids' rests say; a block without footprints still moves by its rests."""
    config = CollectionConfig(
        objects=("rigid_block", "gel_block"),
        protocol=dataclasses.replace(AUTHORS_PROTOCOL, per_object={}),
        rig=RigConfig(
            contact_centre_x_mm=(-1.0, 1.0), contact_centre_y_mm=(-1.5, 1.5), pad_rotation_deg=180.0
        ),
    )
    still = ((0.0, 0.0), (0.0, 0.0))
    real = _side(
        {"gel": _placed((-30.0, 20.0), still[0]), "rigid": _placed((-20.0, -10.0), still[0])},
        {"gel": _footprint(124.0, 106.0)},
    )
    sim = _side(
        {"gel": _placed((0.0, 0.0), still[0]), "rigid": _placed((-10.0, -12.0), still[0])},
        {"gel": _footprint(112.0, 112.0)},
    )
    pitch = 0.0667
    fitted, record = placement_update(config, real, sim, (pitch, pitch))
    gel = fitted.rig.per_object["gel_block"]
    dx, dy = record["gel_block"]["footprint_shift_px"]
    assert (dx, dy) == (pytest.approx(12.0, abs=0.5), pytest.approx(-6.0, abs=0.5))
    assert gel.contact_centre_x_mm == pytest.approx((-1.0 + 12.0 * pitch, 1.0 + 12.0 * pitch), abs=0.04)
    assert gel.contact_centre_y_mm == pytest.approx((-1.5 - 6.0 * pitch, 1.5 - 6.0 * pitch), abs=0.04)
    rigid = fitted.rig.per_object["rigid_block"]
    assert rigid.contact_centre_x_mm == pytest.approx((-1.0 - 10.0 * pitch, 1.0 - 10.0 * pitch))


def test_the_fit_recovers_a_simulated_rigs_placement(tmp_path: Path) -> None:
    """A recording made with a known rolling compliance and centre is fitted from a rig without
    either: two rounds bring the rolling within 0.25 mm/N and the centre within 0.25 mm."""
    from letac.collect.runner import collect_dataset

    truth = RigOverride(
        contact_centre_x_mm=(-0.9, -0.5),
        contact_centre_y_mm=(0.1, 0.5),
        rolling_compliance_mm_per_n=(1.0, 0.5),
    )
    print_only = {"rigid_block": AUTHORS_PROTOCOL.per_object["rigid_block"]}
    base = CollectionConfig(
        objects=("rigid_block",),
        trials_per_object=32,
        seed=3,
        sensor_profile="default",
        protocol=dataclasses.replace(AUTHORS_PROTOCOL, per_object=print_only),
        rig=RigConfig(
            contact_centre_x_mm=(-0.2, 0.2), contact_centre_y_mm=(-0.2, 0.2), pad_rotation_deg=180.0
        ),
    )
    recorded = dataclasses.replace(
        base, seed=11, rig=dataclasses.replace(base.rig, per_object={"rigid_block": truth})
    )
    collect_dataset(recorded, tmp_path / "real.zarr", workers=1)
    fitted, history = fit_rig(
        tmp_path / "real.zarr",
        base,
        iterations=2,
        trials_per_object=32,
        measure_trials_per_material=32,
        workers=1,
    )
    got = fitted.rig.per_object["rigid_block"]
    assert len(history) == 2
    assert got.rolling_compliance_mm_per_n is not None
    assert got.rolling_compliance_mm_per_n == pytest.approx(truth.rolling_compliance_mm_per_n, abs=0.25)
    for axis in ("contact_centre_x_mm", "contact_centre_y_mm"):
        mid = sum(getattr(got, axis)) / 2.0
        assert mid == pytest.approx(sum(getattr(truth, axis)) / 2.0, abs=0.25), axis
    assert math.isfinite(history[-1]["rigid_block"]["real_travel_px_per_mm"][0])


def test_fit_rig_refuses_to_overwrite_and_wants_a_toml(
    tmp_path: Path, letac_cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "collect.toml"
    config.write_text('sensor_profile = "default"\n')
    existing = tmp_path / "fitted.toml"
    existing.write_text("# a user's file\n")
    args = ["sensor", "fit-rig", "--data", str(tmp_path), "--config", str(config)]
    assert letac_cli([*args, "--out", str(existing)]) == 2
    assert "--force" in capsys.readouterr().err
    assert existing.read_text() == "# a user's file\n"
    assert letac_cli([*args, "--out", str(tmp_path / "fitted.json")]) == 2
    assert ".toml" in capsys.readouterr().err
