"""model_response / plot_response / `letac eval-response` on the stand-in model and a tiny untrained one.

References: the frames are rebuilt here through the world's own sensor path (not the renderer
call model_response uses) and solved one at a time; the width is checked through the contact
law's forward direction (force_at) rather than the inverse the function uses; the stand-in's
embedding of the no-contact frame is known in closed form; slip is checked against Coulomb's
capacity mu F.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from letac.cli.main import main
from letac.control.mpc_problem import solve_layer
from letac.control.standin import StandInModel, standin_model
from letac.errors import InputError
from letac.learning.checkpoint import save_checkpoint
from letac.learning.model import LeTacModel
from letac.learning.response import (
    LOAD_SETTLE_S,
    VISIBLE_THRESHOLD_DN,
    ResponseTable,
    model_response,
    plot_response,
)
from letac.physics.objects import ObjectSpec, load_catalogue
from letac.sim.world import GraspWorld, TrialSetup
from letac.tactile.contact import contact_visible_fraction
from letac.tactile.render import GelSightRenderer

FORCES_N = (1.0, 4.0, 12.0)


@pytest.fixture(scope="module")
def objects() -> dict[str, ObjectSpec]:
    catalogue = load_catalogue()
    return {name: catalogue[name] for name in ("rigid_block", "bagel", "egg")}


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    return GelSightRenderer().reference_frame().image


@pytest.fixture(scope="module")
def standin(reference: np.ndarray) -> StandInModel:
    return standin_model(reference)


@pytest.fixture(scope="module")
def table(standin: StandInModel, objects: dict[str, ObjectSpec]) -> ResponseTable:
    return model_response(standin, objects, FORCES_N)


def test_shapes_and_grip_force(table: ResponseTable, objects: dict[str, ObjectSpec]) -> None:
    assert table.object_names == tuple(objects)
    np.testing.assert_array_equal(table.forces_n, FORCES_N)
    for arr in (table.travel_mm, table.visible_fraction, table.width_mm, table.grip_force_n, table.sliding):
        assert arr.shape == (3, 3)
    assert np.all(np.isfinite(table.travel_mm))
    assert table.source == "in-memory" and not table.sliding.any()
    # the world holds the requested force (less a little stress relaxation over the settle time)
    np.testing.assert_allclose(table.grip_force_n, np.broadcast_to(FORCES_N, (3, 3)), rtol=0.01)
    # the width gives that force by the forward contact law
    for i, obj in enumerate(objects.values()):
        law = GraspWorld(obj, None, setup=TrialSetup(), hand_over=False, gravity_m_s2=0.0).law
        forward = [law.force_at(obj.width_mm - w) for w in table.width_mm[i]]
        np.testing.assert_allclose(forward, FORCES_N, rtol=1e-6)


def test_same_seed_same_table(
    standin: StandInModel, objects: dict[str, ObjectSpec], table: ResponseTable
) -> None:
    again = model_response(standin, objects, FORCES_N)
    for name in ("travel_mm", "visible_fraction", "width_mm", "grip_force_n", "sliding"):
        np.testing.assert_array_equal(getattr(again, name), getattr(table, name))
    assert again.no_contact_travel_mm == table.no_contact_travel_mm
    other = model_response(standin, {"rigid_block": objects["rigid_block"]}, FORCES_N, seed=5)
    assert not np.array_equal(other.travel_mm, table.travel_mm[:1])  # another sensor-noise frame


def test_travel_equals_a_direct_solve_of_the_sensor_frame(
    table: ResponseTable, standin: StandInModel, objects: dict[str, ObjectSpec]
) -> None:
    for i, obj in enumerate(objects.values()):
        for j in range(len(FORCES_N)):
            world = GraspWorld(
                obj,
                None,
                setup=TrialSetup(),
                hand_over=False,
                gravity_m_s2=0.0,
                initial_width_mm=float(table.width_mm[i, j]),
            )
            world.advance(LOAD_SETTLE_S)
            frame = world.sensor.read_frame().image
            f = standin.encoder.encode(frame)
            widths = solve_layer(standin.layer_config, standin.a_f, standin.l_f, f, table.width_mm[i, j], 0.0)
            assert table.travel_mm[i, j] == pytest.approx(widths[-1] - table.width_mm[i, j], abs=1e-9)


def test_no_contact_case_in_closed_form(table: ResponseTable, standin: StandInModel) -> None:
    assert table.no_contact_visible_fraction == 0.0  # seed 0: the reference frame itself
    # the stand-in maps the reference frame to f = -e_0 (zero contrast, zero projected difference)
    f = np.zeros(standin.encoder.embedding_dim)
    f[0] = -1.0
    widths = solve_layer(standin.layer_config, standin.a_f, standin.l_f, f, 30.0, 0.0)
    assert table.no_contact_travel_mm == pytest.approx(widths[-1] - 30.0, abs=1e-9)
    assert table.no_contact_travel_mm < 0.0  # an empty frame makes the controller close
    noisy = model_response(standin, {"rigid_block": load_catalogue()["rigid_block"]}, (4.0,), seed=3)
    assert noisy.no_contact_visible_fraction < 0.002  # another noise frame still reads as empty


def test_visible_fraction(table: ResponseTable, reference: np.ndarray) -> None:
    rigid = table.object_names.index("rigid_block")
    assert np.all(table.visible_fraction[rigid, 1:] > 0.02) and table.visible[rigid, -1]
    # the visibility grows with the force on a rigid press
    assert np.all(np.diff(table.visible_fraction[rigid]) >= 0.0)
    assert contact_visible_fraction(reference, reference, VISIBLE_THRESHOLD_DN) == 0.0


def test_tangential_load_shears_and_slips_by_coulomb(
    standin: StandInModel, objects: dict[str, ObjectSpec], table: ResponseTable
) -> None:
    load_n = 2.0
    loaded = model_response(standin, objects, FORCES_N, load_n=load_n)
    for i, obj in enumerate(objects.values()):
        capacity = (obj.mu_gel + obj.mu_dummy) * np.asarray(FORCES_N)
        clear = np.abs(capacity - load_n) > 0.1
        np.testing.assert_array_equal(loaded.sliding[i][clear], (load_n > capacity)[clear])
    held = ~loaded.sliding
    assert held.any()
    # where the object sticks, the frame is still a press at the same force, but the shear moves
    # the markers, so the model sees another frame
    np.testing.assert_allclose(loaded.grip_force_n[held], table.grip_force_n[held], rtol=1e-12)
    assert not np.array_equal(loaded.travel_mm[held], table.travel_mm[held])


def test_bad_inputs(standin: StandInModel, objects: dict[str, ObjectSpec]) -> None:
    with pytest.raises(InputError, match="forces_n"):
        model_response(standin, objects, (0.0, 1.0))
    with pytest.raises(InputError, match="forces_n"):
        model_response(standin, objects, ())
    with pytest.raises(InputError, match="object"):
        model_response(standin, {}, (1.0,))
    with pytest.raises(InputError, match="load_n"):
        model_response(standin, objects, (1.0,), load_n=float("nan"))


def test_plot_writes_a_png(table: ResponseTable, tmp_path: Path) -> None:
    out = plot_response(table, tmp_path / "response.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------------------------------------------------ CLI
@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from conftest_helpers import tiny_model_config

    torch.manual_seed(0)
    model = LeTacModel(tiny_model_config()).eval()
    path = tmp_path_factory.mktemp("response") / "tiny.pt"
    save_checkpoint(path, model.config, model.state_dict(), {"seed": 0})
    return path


def run_cli(args: list[str]) -> int:
    try:
        main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def test_cli_json_matches_the_library(tiny_checkpoint: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["eval-response", "--checkpoint", str(tiny_checkpoint), "--objects", "rigid_block,tomato"]
    assert run_cli([*args, "--forces", "2,8", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["objects"] == ["rigid_block", "tomato"] and payload["forces_n"] == [2.0, 8.0]
    assert payload["plot"] is None
    catalogue = load_catalogue()
    direct = model_response(tiny_checkpoint, {n: catalogue[n] for n in ("rigid_block", "tomato")}, (2.0, 8.0))
    for i, name in enumerate(direct.object_names):
        np.testing.assert_allclose(payload["travel_mm"][name], direct.travel_mm[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(payload["visible_fraction"][name], direct.visible_fraction[i])
    assert payload["no_contact_travel_mm"] == pytest.approx(direct.no_contact_travel_mm, abs=1e-12)


def test_cli_refuses_to_overwrite_without_force(
    tiny_checkpoint: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plot.png"
    out.write_bytes(b"keep me")
    args = [
        "eval-response",
        "--checkpoint",
        str(tiny_checkpoint),
        "--objects",
        "rigid_block",
        "--forces",
        "4",
    ]
    assert run_cli([*args, "--out", str(out)]) == 2
    assert out.read_bytes() == b"keep me"
    assert "--force" in capsys.readouterr().err
    assert run_cli([*args, "--out", str(out), "--force"]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    text = capsys.readouterr().out
    assert "rigid_block" in text and "plot:" in text


def test_cli_errors_are_one_line(tiny_checkpoint: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["eval-response", "--checkpoint", str(tiny_checkpoint)]
    for extra in (["--objects", "no_such_thing"], ["--forces", "1,-2"], ["--out", "x.jpg"]):
        assert run_cli([*base, *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("letac: error:") and "\n" not in err


def test_on_a_profiled_sensor_the_frames_and_the_pad_are_the_sensors(objects: dict[str, ObjectSpec]) -> None:
    """With ``sensor`` the table is the direct solve of the frame that sensor renders in a world
    built on it (its frame size, background and gel pad), as a closed loop on that profile sees
    it; a sensor and a renderer config together are refused."""
    from letac.tactile.render import RenderConfig, SimulatedGelSight
    from letac.tactile.render.profile import shared_profile

    sensor = SimulatedGelSight(profile=shared_profile("default"))
    model = standin_model(sensor.reference_frame().image)
    block = {"rigid_block": objects["rigid_block"]}
    profiled = model_response(model, block, (4.0,), sensor=sensor)
    world = GraspWorld(
        objects["rigid_block"], None, renderer=sensor, setup=TrialSetup(), hand_over=False,
        gravity_m_s2=0.0, initial_width_mm=float(profiled.width_mm[0, 0]),
    )  # fmt: skip
    world.advance(LOAD_SETTLE_S)
    frame = sensor.render(world.contact_patch(), seq=0, with_truth=False).image
    assert frame.shape == (224, 224, 3)
    f = model.encoder.encode(frame)
    widths = solve_layer(model.layer_config, model.a_f, model.l_f, f, profiled.width_mm[0, 0], 0.0)
    assert profiled.travel_mm[0, 0] == pytest.approx(widths[-1] - profiled.width_mm[0, 0], abs=1e-9)
    assert profiled.grip_force_n[0, 0] == pytest.approx(4.0, rel=0.05)
    with pytest.raises(InputError, match="not both"):
        model_response(model, block, (4.0,), sensor=sensor, renderer_config=RenderConfig())
