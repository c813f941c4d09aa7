"""letac.sensor.compare and ``letac sensor compare`` on small recordings the tests render: the
same frames in the authors' layout and in a letac store agree; a known noise mismatch is found
as the worst figure; the ratio rule; the CLI's JSON, montage and overwrite refusal; the real
development folder (``shared``)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from letac.datasets import DatasetWriter, TrialData
from letac.sensor.compare import (
    CompareOptions,
    canonical_material,
    compare_sides,
    deviation,
    fidelity_montage,
    measure_recording,
)
from letac.sensor.recording import open_recording, sample_evenly
from letac.tactile.render import GelSightRenderer, RenderConfig
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec

# (authors' object folder, authors' objname, catalogue object, gel depth mm, conformity, shear mm)
BLOCKS = (
    ("3D_printing_1", "rigid_black_18", "rigid_block", 0.35, 0.0, 0.06),
    ("gel", "gel", "gel_block", 0.15, 0.6, 0.12),
)
STILL = 3
FRAMES = 10
TRIALS = 2


@dataclasses.dataclass
class SynthTrial:
    number: int
    block: tuple[str, str, str, float, float, float] | None  # None: no contact
    frames: np.ndarray
    widths: np.ndarray
    p_slip_mm: float


def synth_trials(config: RenderConfig) -> list[SynthTrial]:
    """Rendered trials: per block TRIALS release trials (STILL still frames, then opening at
    0.1 mm a frame, slip 1 mm above the first width) and two no-contact recordings."""
    renderer = GelSightRenderer(config)
    out: list[SynthTrial] = []
    seq = 0
    for b, block in enumerate(BLOCKS):
        _, _, _, depth, conformity, shear = block
        for n in range(TRIALS):
            frames = []
            widths = []
            for k in range(FRAMES):
                opening = max(0, k - STILL + 1)
                d = depth * (1.0 - 0.04 * opening)
                patch = ContactPatch(
                    surface=SurfaceSpec(kind=SurfaceKind.BOX, size_mm=(7.0, 6.0), fillet_mm=1.0),
                    gel_depth_mm=d,
                    squeeze_mm=d / max(1.0 - conformity, 0.1),
                    conformity=conformity,
                    center_mm=(0.8 * n - 0.4, 0.5),
                    shear_mm=(shear * k / FRAMES, 0.0),
                    normal_force_n=5.0,
                )
                seq += 1
                frames.append(renderer.render(patch, seq=seq, with_truth=False).image)
                widths.append(10.0 + 0.1 * opening)
            out.append(SynthTrial(10 * b + n, block, np.stack(frames), np.array(widths), 11.0))
    for n in range(2):
        frames = [renderer.render(None, seq=(seq := seq + 1), with_truth=False).image for _ in range(6)]
        out.append(SynthTrial(90 + n, None, np.stack(frames), np.full(6, 30.0), math.nan))
    return out


def write_authors_folder(root: Path, trials: list[SynthTrial]) -> list[SynthTrial]:
    """The trials in the authors' layout (JPEG, stages split where the width changes); returns
    the trials with their frames as the JPEGs decode (the codec adds noise of its own)."""
    labels: dict[str, dict[str, float]] = {}
    out: list[SynthTrial] = []
    for t in trials:
        decoded = np.empty_like(t.frames)
        obj, objname = (t.block[0], t.block[1]) if t.block else ("empty", "empty")
        x, y = (1.5, 2.0) if t.block else (0, 0)
        stages: list[list[int]] = []
        for k in range(len(t.widths)):
            if not stages or t.widths[k] != t.widths[stages[-1][0]]:
                stages.append([])
            stages[-1].append(k)
        for s, ks in enumerate(stages, start=1):
            w0 = t.widths[ks[0]]
            d = root / obj / f"tr_{t.number}_dp_{s}_{objname}_x_{x}_y_{y}_gp_{w0}"
            d.mkdir(parents=True)
            for k in ks:
                path = d / f"gp_{t.widths[k]}_frame{k + 1:06d}.jpg"
                cv2.imwrite(str(path), cv2.cvtColor(t.frames[k], cv2.COLOR_RGB2BGR))
                decoded[k] = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
        if t.block:
            labels.setdefault(obj, {})[str(t.number)] = t.p_slip_mm
        out.append(dataclasses.replace(t, frames=decoded))
    for obj, lab in labels.items():
        np.save(root / f"{obj}.npy", lab, allow_pickle=True)  # type: ignore[arg-type]
    return out


def write_store(
    root: Path,
    trials: list[SynthTrial],
    skip: str = "",
    load_r_mm: dict[int, float] | None = None,
    out_of_contact_last: int = 0,
) -> None:
    """The trials as a letac store (sensor variant 0 in each trial's metadata), without ``skip``;
    ``load_r_mm`` (trial number -> offset norm, mm; no-contact trials 0) records the trials'
    offsets (None: none recorded), a contact trial without a slip width is "no_slip"; the last
    ``out_of_contact_last`` frames of each contact trial are recorded out of contact."""
    writer = DatasetWriter(root, {"config": {"test": True}, "code_version": "test"})
    for t in trials:
        obj = t.block[2] if t.block else "empty"
        if obj == skip:
            continue
        n = len(t.widths)
        kind = ("measured" if math.isfinite(t.p_slip_mm) else "no_slip") if t.block else "empty"
        offset = math.nan if load_r_mm is None else (load_r_mm[t.number] if t.block else 0.0)
        writer.write(
            TrialData(
                trial_id=f"{obj}-{t.number:05d}",
                material=obj,
                object_name=obj,
                label_kind=kind,
                frames=t.frames,
                width_mm=t.widths,
                velocity_mm_s=np.zeros(n),
                label_mm=np.full(n, t.p_slip_mm if t.block else 28.5),
                load_n=np.full(n, 3.0 if t.block else 0.0),
                in_contact=(np.arange(n) < n - out_of_contact_last) & (t.block is not None),
                time_s=np.arange(n) / 60.0,
                load_r_mm=offset,
                p_slip_mm=t.p_slip_mm,
                extra={"sensor_variant": 0},
            )
        )
    writer.finish()


@pytest.fixture(scope="module")
def base_trials() -> list[SynthTrial]:
    return synth_trials(dataclasses.replace(RenderConfig.letac_dataset_224(), noise_std=1.0))


def test_same_frames_in_both_formats_agree(tmp_path: Path, base_trials: list[SynthTrial]) -> None:
    decoded = write_authors_folder(tmp_path / "real", base_trials)
    write_store(tmp_path / "sim", decoded)
    real, sim = open_recording(tmp_path / "real"), open_recording(tmp_path / "sim")
    assert (real.format, sim.format) == ("authors", "letac")
    assert {canonical_material(m) for m in real.materials()} == {"rigid", "gel"}
    assert {canonical_material(m) for m in sim.materials()} == {"rigid", "gel"}
    report = compare_sides(measure_recording(real), measure_recording(sim))
    out = report.to_json()
    # the same pixels, read by the two readers: every figure agrees
    assert out["worst_ratio"] == pytest.approx(1.0, abs=1e-9), out["worst_figure"]
    rows = {(f["material"], f["name"]): f for f in out["figures"]}
    for mat in ("rigid", "gel"):
        assert rows[(mat, "squeeze_still_frames")]["real"] == STILL
        assert rows[(mat, "squeeze_frames")]["sim"] == FRAMES
        assert rows[(mat, "squeeze_margin_mm")]["real"] == pytest.approx(1.0)
        assert rows[(mat, "marker_shift_px")]["real"] > 0.03  # the sheared, bulged gel moves the dots
    # the rigid block dents deeper and sharper than the gel block: a larger imprint
    assert rows[("rigid", "imprint_area_fraction")]["real"] > rows[("gel", "imprint_area_fraction")]["real"]
    entering = set(out["figures_in_worst_ratio"])
    assert "lattice_cols" in entering and "rigid.marker_shift_px" in entering
    assert "lattice_orientation_deg" not in entering and "noise_frame_std_r_dn" not in entering
    assert all(f["reason"] for f in out["figures"] if not f["in_worst_ratio"])
    # the first frames of a trial alone, in either format, are those of the whole trial
    for rec in (real, sim):
        trial = next(t for t in rec.trials if not t.no_contact)
        whole = rec.frames(trial.trial_id)
        assert np.array_equal(rec.frames(trial.trial_id, count=STILL), whole[:STILL])
        assert np.array_equal(rec.frames(trial.trial_id, count=len(whole) + 5), whole)


def test_a_noise_mismatch_is_the_worst_figure(tmp_path: Path, base_trials: list[SynthTrial]) -> None:
    noisy = synth_trials(dataclasses.replace(RenderConfig.letac_dataset_224(), noise_std=2.0))
    write_store(tmp_path / "real", base_trials)
    write_store(tmp_path / "sim", noisy, skip="gel_block")
    report = compare_sides(
        measure_recording(open_recording(tmp_path / "real")),
        measure_recording(open_recording(tmp_path / "sim")),
    )
    out = report.to_json()
    assert out["worst_figure"].startswith("noise_diff_std_")
    assert out["worst_ratio"] == pytest.approx(2.0, rel=0.1)
    gel = [f for f in out["figures"] if f["material"] == "gel"]
    assert gel and all(not f["in_worst_ratio"] or f["sim"] is None for f in gel)
    assert all(f["reason"] == "no gel trials on the sim side" for f in gel)
    assert not any(name.startswith("gel.") for name in out["figures_in_worst_ratio"])


def test_deviation_rule() -> None:
    assert deviation(2.0, 4.0, 0.1) == pytest.approx(2.0)
    assert deviation(4.0, 2.0, 0.1) == pytest.approx(2.0)
    assert deviation(-9.0, -3.0, 1.0) == pytest.approx(3.0)
    assert deviation(0.01, 0.03, 0.05) == 1.0  # both within the floor
    assert deviation(0.0, 1.0, 0.05) == pytest.approx(20.0)  # ~0 on one side only
    assert deviation(-10.0, 0.0, 1.0) == pytest.approx(10.0)
    assert math.isinf(deviation(-3.0, 3.0, 1.0))
    assert math.isnan(deviation(math.nan, 1.0, 0.1))
    assert sample_evenly(list(range(10)), 3) == [0, 4, 9]  # type: ignore[arg-type]


def test_cli_json_montage_and_overwrite(
    tmp_path: Path,
    base_trials: list[SynthTrial],
    capsys: pytest.CaptureFixture[str],
    letac_cli: Callable[[list[str]], int],
) -> None:
    run_cli = letac_cli
    write_authors_folder(tmp_path / "real", base_trials)
    write_store(tmp_path / "sim", base_trials)
    out = tmp_path / "fid"
    args = ["sensor", "compare", "--real", str(tmp_path / "real"), "--sim", str(tmp_path / "sim")]
    assert run_cli([*args, "--json", "--out", str(out), "--max-trials-per-material", "1"]) == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((out / "fidelity.json").read_text())
    assert printed == saved
    assert printed["options"] == {"max_trials_per_material": 1}
    assert printed["real"]["counts"]["rigid"] == {
        "trials": TRIALS,
        "trials_measured": 1,
        "frames_measured": FRAMES,
        "frames_lost": 0,
        "skipped_no_reference": 0,
        "trials_with_slip": TRIALS,
    }
    montage = cv2.imread(str(out / "montage.png"))
    assert montage is not None
    # columns: no contact, rigid, gel; rows: real, sim, two difference images (18 px captions)
    assert montage.shape == (6 * (224 + 18), 3 * 224 + 2 * 4, 3)
    assert run_cli([*args, "--out", str(out)]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert run_cli([*args, "--out", str(out), "--force", "--max-trials-per-material", "1"]) == 0
    text = capsys.readouterr().out
    assert "worst_ratio" in text and "wrote" in text
    assert run_cli([*args, "--max-trials-per-material", "0"]) == 2
    assert "--max-trials-per-material must be >= 1" in capsys.readouterr().err
    assert (
        run_cli(["sensor", "compare", "--real", str(tmp_path / "nowhere"), "--sim", str(tmp_path / "sim")])
        == 2
    )
    assert "no such folder" in capsys.readouterr().err


def test_a_side_without_no_contact_frames_says_why(tmp_path: Path, base_trials: list[SynthTrial]) -> None:
    write_store(tmp_path / "real", base_trials)
    write_store(tmp_path / "sim", base_trials, skip="empty")
    sim = measure_recording(open_recording(tmp_path / "sim"))
    assert sim.lattice is None and sim.noise is None and sim.sensors == 0
    assert any("no no-contact trials" in n for n in sim.notes)
    assert sim.materials["rigid"].skipped_no_reference == TRIALS
    out = compare_sides(measure_recording(open_recording(tmp_path / "real")), sim).to_json()
    rows = {(f["material"], f["name"]): f for f in out["figures"]}
    assert rows[(None, "lattice_cols")]["reason"] == "not measurable on the sim side"
    assert rows[("gel", "marker_shift_px")]["sim"] is None
    # the squeeze window needs no reference: still compared
    assert rows[("gel", "squeeze_frames")]["deviation"] == 1.0
    assert set(out["figures_in_worst_ratio"]) >= {"frame_height_px", "gel.squeeze_frames"}
    assert "lattice_cols" not in out["figures_in_worst_ratio"]


def test_montage_keeps_native_sizes(tmp_path: Path, base_trials: list[SynthTrial]) -> None:
    small = synth_trials(dataclasses.replace(RenderConfig.letac_dataset_224(), height_px=200, width_px=180))
    write_store(tmp_path / "real", base_trials)
    write_store(tmp_path / "sim", small)
    report = compare_sides(
        measure_recording(open_recording(tmp_path / "real"), CompareOptions(max_trials_per_material=1)),
        measure_recording(open_recording(tmp_path / "sim"), CompareOptions(max_trials_per_material=1)),
    )
    image = fidelity_montage(report)
    assert image.shape == (6 * (224 + 18), 3 * 224 + 2 * 4, 3)
    rows = {f.name: f for f in report.rows if f.material is None}
    assert (rows["frame_height_px"].real, rows["frame_height_px"].sim) == (224, 200)
    assert rows["frame_width_px"].deviation == pytest.approx(224 / 180)


@pytest.mark.shared
def test_real_dev_folder_figures(real_dev_dir: Path) -> None:
    side = measure_recording(open_recording(real_dev_dir), CompareOptions(max_trials_per_material=2))
    assert side.format == "authors" and side.image_shape == (224, 224)
    lat = side.lattice
    assert lat is not None
    assert (lat["cols"], lat["rows"]) == (10, 14)
    assert lat["spacing_x_px"] == pytest.approx(21.3, abs=0.3)
    assert lat["spacing_y_px"] == pytest.approx(15.9, abs=0.3)
    assert (lat["dot_w_px"], lat["dot_h_px"]) == (5, 4)
    # issue 14's "std of frame differences": 1.4 / 1.2 / 1.8 DN
    assert side.noise is not None
    assert side.noise.diff_std_dn == pytest.approx((1.4, 1.2, 1.8), abs=0.1)
    assert set(side.materials) == {"rigid", "hard_rubber", "soft_rubber", "gel"}
    for fig in side.materials.values():
        assert fig.frames_measured > 0 and fig.frames_lost == 0
        assert 5 <= fig.still_frames <= 7 and fig.n_frames in (20, 30)
        assert 0.0 < fig.margin_mm < 2.0
    # the authors' rig starts every trial of a block at one width (soft rubber: two sessions)
    starts = {name: (fig.start_width_mm, fig.start_width_spread_mm) for name, fig in side.materials.items()}
    assert starts["rigid"] == pytest.approx((17.70, 0.0), abs=0.01)
    assert starts["hard_rubber"] == pytest.approx((7.60, 0.0), abs=0.01)
    assert starts["gel"] == pytest.approx((8.70, 0.0), abs=0.01)
    assert starts["soft_rubber"] == pytest.approx((16.40, 0.30), abs=0.01)
    # at that one width the still frames follow the load, above their chance level, within each
    # block; the soft rubber's two blocks (start widths 0.3 mm apart) pooled read 0.063 DN/mm,
    # within them 0.01
    response = {name: fig.load_response_dn_per_mm for name, fig in side.materials.items()}
    assert min(response["rigid"], response["hard_rubber"], response["gel"]) > 0.03
    assert response["soft_rubber"] < 0.02
    # what a block prints at its start grows with its load for the soft blocks, not the print
    area_load = {name: fig.imprint_area_load_correlation for name, fig in side.materials.items()}
    assert abs(area_load["rigid"]) < 0.2
    assert min(area_load["hard_rubber"], area_load["soft_rubber"], area_load["gel"]) > 0.3


def test_the_protocols_load_figures(tmp_path: Path, base_trials: list[SynthTrial]) -> None:
    """No-load share, median offset of the loaded trials and the slope of the slip width on the
    offset, from the trials' offsets and labels (closed forms); reported, not in the worst
    ratio; a store that does not record offsets leaves them undefined."""
    rigid = next(t for t in base_trials if t.block and t.block[2] == "rigid_block")
    offsets = (0.0, 2.0, 4.0, 6.0, 8.0)
    loaded = [
        dataclasses.replace(rigid, number=i, p_slip_mm=12.0 - 0.1 * r if r > 0.0 else math.nan)
        for i, r in enumerate(offsets)
    ]
    empty = [t for t in base_trials if t.block is None]
    write_store(tmp_path / "loads", loaded + empty, load_r_mm=dict(enumerate(offsets)))
    write_store(tmp_path / "unknown", base_trials)  # no offsets recorded
    loads = measure_recording(open_recording(tmp_path / "loads"))
    rigid_fig = loads.materials["rigid"]
    assert rigid_fig.no_load_fraction == pytest.approx(0.2)
    assert rigid_fig.offset_r_median_mm == pytest.approx(5.0)
    assert rigid_fig.slip_width_slope_mm_per_mm == pytest.approx(-0.1, abs=1e-9)
    out = compare_sides(loads, measure_recording(open_recording(tmp_path / "unknown"))).to_json()
    rows = {(f["material"], f["name"]): f for f in out["figures"]}
    for name in ("no_load_fraction", "offset_r_median_mm", "slip_width_slope_mm_per_mm"):
        row = rows[("rigid", name)]
        assert not row["in_worst_ratio"] and row["reason"]
        assert row["sim"] is None  # the store without offsets
        assert f"rigid.{name}" not in out["figures_in_worst_ratio"]


def test_the_imprint_area_split_by_load(tmp_path: Path, base_trials: list[SynthTrial]) -> None:
    """``imprint_area_no_load`` / ``_loaded``: the median imprint area over the frames of the
    trials without / with a load. A no-load trial that shows nothing (no-contact frames, though
    recorded as in contact) reads 0, the loaded ones the rendered block's own area; reported
    beside the table, not in the worst ratio."""
    rigid = [t for t in base_trials if t.block and t.block[2] == "rigid_block"]
    empty = [t for t in base_trials if t.block is None]
    blank = dataclasses.replace(
        rigid[0], number=7, frames=np.repeat(empty[0].frames[:1], len(rigid[0].widths), axis=0)
    )
    trials = [blank, *rigid, *empty]
    offsets = {blank.number: 0.0, rigid[0].number: 3.0, rigid[1].number: 5.0}
    write_store(tmp_path / "split", trials, load_r_mm={**offsets, **{t.number: 0.0 for t in empty}})
    side = measure_recording(open_recording(tmp_path / "split"))
    fig = side.materials["rigid"]
    assert fig.imprint_area_no_load == pytest.approx(0.0, abs=1e-3)
    write_store(tmp_path / "alone", [*rigid, *empty])
    loaded_alone = measure_recording(open_recording(tmp_path / "alone"))
    assert fig.imprint_area_loaded == pytest.approx(loaded_alone.materials["rigid"].imprint_area_fraction)
    assert fig.imprint_area_loaded > 0.02
    rows = {(f["material"], f["name"]): f for f in compare_sides(side, side).to_json()["figures"]}
    names = ("imprint_area_no_load", "imprint_area_loaded", "load_response_dn_per_mm", "start_width_mm")
    for name in (*names, "start_width_spread_mm"):
        assert not rows[("rigid", name)]["in_worst_ratio"] and rows[("rigid", name)]["reason"]
    assert fig.start_width_mm == pytest.approx(10.0) and fig.start_width_spread_mm == pytest.approx(0.0)


def test_a_capped_sample_keeps_the_share_of_trials_without_a_load() -> None:
    """``sample_by_load``: a recording whose unloaded trials come in a run (as the authors'
    3D_printing_3 does) gives every cap the same share of them; an even spread over the whole
    recording does not. Unknown loads fall back to the even spread."""
    from letac.sensor.compare import sample_by_load
    from letac.sensor.recording import RecordedTrial

    def trial(i: int, r: float) -> RecordedTrial:
        return RecordedTrial(
            trial_id=f"t{i:03d}", material="rigid", no_contact=False, sensor_key="default",
            width_mm=np.zeros(3), in_contact=np.ones(3, dtype=bool), p_slip_mm=math.nan, load_r_mm=r,
        )  # fmt: skip

    # 100 trials: 30 without a load, all in one run in the middle
    trials = [trial(i, 0.0 if 40 <= i < 70 else 5.0) for i in range(100)]
    for cap in (10, 12, 20, 40):
        chosen = sample_by_load(trials, cap)
        assert len(chosen) == cap
        assert sum(t.load_r_mm == 0.0 for t in chosen) == round(0.3 * cap), cap
        assert [t.trial_id for t in chosen] == sorted(t.trial_id for t in chosen)  # recording order
    plain = sample_evenly(trials, 12)
    assert sum(t.load_r_mm == 0.0 for t in plain) != round(0.3 * 12)
    unknown = [dataclasses.replace(t, load_r_mm=math.nan) for t in trials]
    assert sample_by_load(unknown, 12) == sample_evenly(unknown, 12)


def test_the_darkening_kept_at_the_slip(tmp_path: Path, base_trials: list[SynthTrial]) -> None:
    """``darkening_kept_at_slip``: a view darkened by a uniform 8 DN on every contact frame keeps
    all of it at the slip (the frame nearest the slip width, here the last); one whose darkening
    fades from 8 to 4 DN over the trial keeps about half; reported, not in the worst ratio."""

    def darkened(fade: bool) -> list[SynthTrial]:
        def change(t: SynthTrial) -> SynthTrial:
            dark = np.linspace(8.0, 4.0 if fade else 8.0, len(t.frames))[:, None, None, None]
            frames = np.clip(t.frames.astype(np.float64) - dark, 0, 255).astype(np.uint8)
            return dataclasses.replace(t, frames=frames, p_slip_mm=float(t.widths[-1]))

        return [t if t.block is None else change(t) for t in base_trials]

    write_store(tmp_path / "kept", darkened(False))
    write_store(tmp_path / "faded", darkened(True))
    kept = measure_recording(open_recording(tmp_path / "kept"))
    faded = measure_recording(open_recording(tmp_path / "faded"))
    for name in ("rigid", "gel"):
        assert kept.materials[name].darkening_kept_at_slip == pytest.approx(1.0, abs=0.12)
        assert faded.materials[name].darkening_kept_at_slip == pytest.approx(0.5, abs=0.12)
        assert kept.materials[name].darkening_kept_at_end == pytest.approx(1.0, abs=0.12)
        assert faded.materials[name].darkening_kept_at_end == pytest.approx(0.5, abs=0.12)
    rows = {(f["material"], f["name"]): f for f in compare_sides(kept, faded).to_json()["figures"]}
    for figure in ("darkening_kept_at_slip", "darkening_kept_at_end"):
        row = rows[("rigid", figure)]
        assert not row["in_worst_ratio"] and row["reason"]


def test_the_darkening_kept_at_the_end_counts_frames_out_of_contact(
    tmp_path: Path, base_trials: list[SynthTrial]
) -> None:
    """``darkening_kept_at_end`` reads the last frame whether or not it is in contact: a view
    darkened by 8 DN to the end keeps all of it with its last two frames out of contact; one
    whose last two frames are the bare no-contact view (the block gone) keeps none of it."""
    bare = next(t for t in base_trials if t.block is None).frames[0]

    def ended(vanish: bool) -> list[SynthTrial]:
        def change(t: SynthTrial) -> SynthTrial:
            frames = np.clip(t.frames.astype(np.float64) - 8.0, 0, 255).astype(np.uint8)
            if vanish:
                frames[-2:] = bare
            return dataclasses.replace(t, frames=frames)

        return [t if t.block is None else change(t) for t in base_trials]

    write_store(tmp_path / "kept", ended(False), out_of_contact_last=2)
    write_store(tmp_path / "gone", ended(True), out_of_contact_last=2)
    kept = measure_recording(open_recording(tmp_path / "kept"))
    gone = measure_recording(open_recording(tmp_path / "gone"))
    for name in ("rigid", "gel"):
        assert kept.materials[name].darkening_kept_at_end == pytest.approx(1.0, abs=0.12)
        assert abs(gone.materials[name].darkening_kept_at_end) < 0.12


def test_the_imprint_kept_at_and_past_the_slip(tmp_path: Path, base_trials: list[SynthTrial]) -> None:
    """``imprint_kept_at_slip`` / ``_past_slip``: the imprint area at the frame nearest the slip
    width (10.4 mm) and 0.3 mm past it (the last frame, 10.7 mm) over the first frame's. Every
    frame the first one: both keep all of it; the last frame the bare no-contact view, recorded
    out of contact (the block gone): nothing is kept past the slip, where it is still read; a slip
    the trial does not come within 0.1 mm of (11.5 mm): no figure. Reported, not in the worst
    ratio."""
    bare = next(t for t in base_trials if t.block is None).frames[0]

    def trials(kind: str) -> list[SynthTrial]:
        def change(t: SynthTrial) -> SynthTrial:
            frames = t.frames.copy()
            if kind == "kept":
                frames[:] = t.frames[0]
            if kind == "gone":
                frames[-1] = bare
            return dataclasses.replace(t, frames=frames, p_slip_mm=11.5 if kind == "far" else 10.4)

        return [t if t.block is None else change(t) for t in base_trials]

    sides = {}
    for kind in ("kept", "gone", "far"):
        write_store(tmp_path / kind, trials(kind), out_of_contact_last=1 if kind == "gone" else 0)
        sides[kind] = measure_recording(open_recording(tmp_path / kind))
    for name in ("rigid", "gel"):
        kept, gone, far = (sides[k].materials[name] for k in ("kept", "gone", "far"))
        assert kept.imprint_kept_at_slip == pytest.approx(1.0, abs=0.05)
        assert kept.imprint_kept_past_slip == pytest.approx(1.0, abs=0.05)
        assert gone.imprint_kept_past_slip < 0.05 < 0.3 < gone.imprint_kept_at_slip
        assert math.isnan(far.imprint_kept_at_slip) and math.isnan(far.imprint_kept_past_slip)
    rows = {
        (f["material"], f["name"]): f
        for f in compare_sides(sides["kept"], sides["gone"]).to_json()["figures"]
    }
    for figure in ("imprint_kept_at_slip", "imprint_kept_past_slip"):
        assert not rows[("rigid", figure)]["in_worst_ratio"] and rows[("rigid", figure)]["reason"]


def _write_placed(
    path: Path,
    config: RenderConfig,
    c0: tuple[float, float],
    travel: tuple[float, float],
    offsets: tuple[tuple[float, float], ...],
) -> None:
    """A store of rendered sphere contacts (3 frames each) whose contact point lies at
    c0 + (a dx, b dy) mm for leader offsets (dx, dy), ``travel`` = (a, b), and two no-contact
    trials."""
    renderer = GelSightRenderer(config)
    a, b = travel
    writer = DatasetWriter(path, {"config": {"test": True}, "code_version": "test"})
    seq = 0
    for i, (dx, dy) in enumerate(offsets):
        patch = ContactPatch(
            surface=SurfaceSpec(SurfaceKind.SPHERE, radius_mm=8.0),
            gel_depth_mm=0.3,
            squeeze_mm=0.3,
            conformity=0.0,
            center_mm=(c0[0] + a * dx, c0[1] + b * dy),
        )
        frames = np.stack(
            [renderer.render(patch, seq=(seq := seq + 1), with_truth=False).image for _ in range(3)]
        )
        writer.write(
            TrialData(
                trial_id=f"rigid_block-{i:05d}", material="rigid_block", object_name="rigid_block",
                label_kind="measured", frames=frames, width_mm=np.full(3, 10.0), velocity_mm_s=np.zeros(3),
                label_mm=np.full(3, 11.0), load_n=np.full(3, 3.0), in_contact=np.ones(3, dtype=bool),
                time_s=np.arange(3) / 60.0, load_r_mm=math.hypot(dx, dy), p_slip_mm=11.0,
                extra={"sensor_variant": 0, "offset_x_mm": dx, "offset_y_mm": dy},
            )
        )  # fmt: skip
    for n in range(2):
        frames = np.stack(
            [renderer.render(None, seq=(seq := seq + 1), with_truth=False).image for _ in range(4)]
        )
        writer.write(
            TrialData(
                trial_id=f"empty-{n:05d}", material="empty", object_name="empty", label_kind="empty",
                frames=frames, width_mm=np.full(4, 30.0), velocity_mm_s=np.zeros(4),
                label_mm=np.full(4, 28.5), load_n=np.zeros(4), in_contact=np.zeros(4, dtype=bool),
                time_s=np.arange(4) / 60.0, load_r_mm=0.0, p_slip_mm=math.nan, extra={"sensor_variant": 0},
            )
        )  # fmt: skip
    writer.finish()


def test_the_placement_figures_follow_the_contact_point(tmp_path: Path) -> None:
    """``imprint_rest_{x,y}_px`` and ``imprint_travel_{x,y}_px_per_mm``: trials whose contact
    point lies at c0 + (a dx, b dy) mm for leader offsets (dx, dy) give back c0 and (a, b) in
    pixels (the disc's centroid, closed forms through the pixel pitch per axis); the offsets are
    read from the store's trial records; reported, not in the worst ratio."""
    config = dataclasses.replace(RenderConfig.letac_dataset_224(), noise_std=1.0)
    c0, a, b = (0.4, -0.3), 0.25, -0.15
    offsets = ((-2.0, -4.0), (0.0, 0.0), (2.0, 4.0), (-1.0, 3.0), (1.0, -3.0), (2.0, -2.0))
    _write_placed(tmp_path / "placed", config, c0, (a, b), offsets)
    recording = open_recording(tmp_path / "placed")
    assert [t.offset_mm for t in recording.trials if not t.no_contact] == list(offsets)
    fig = measure_recording(recording).materials["rigid"]
    px, py = config.mm_per_px, config.pitch_y_mm
    # the synthetic ring's shading is brighter on one side of a cap, which shifts the thresholded
    # disc by up to 0.2 mm; its travel with the contact point is exact
    assert fig.imprint_rest_x_px == pytest.approx(c0[0] / px, abs=3.0)
    assert fig.imprint_rest_y_px == pytest.approx(c0[1] / py, abs=3.0)
    assert fig.imprint_travel_x_px_per_mm == pytest.approx(a / px, rel=0.1)
    assert fig.imprint_travel_y_px_per_mm == pytest.approx(b / py, rel=0.1)
    side = measure_recording(recording)
    rows = {(f["material"], f["name"]): f for f in compare_sides(side, side).to_json()["figures"]}
    row = rows[("rigid", "imprint_travel_x_px_per_mm")]
    assert not row["in_worst_ratio"] and row["reason"]


def test_the_footprint_offset_is_how_far_the_contact_moved(tmp_path: Path) -> None:
    """The same contacts rendered 0.6 mm right and 0.4 mm up of each other: the second side's
    footprint lies (0.6 / p_x, -0.4 / p_y) px from the first's, to within 1.5 px, with a match
    near 1; a side against itself reads no offset. Reported, not in the worst ratio."""
    config = dataclasses.replace(RenderConfig.letac_dataset_224(), noise_std=1.0)
    offsets = ((-2.0, -4.0), (0.0, 0.0), (2.0, 4.0), (1.0, -3.0))
    _write_placed(tmp_path / "here", config, (0.0, 0.0), (0.2, 0.1), offsets)
    _write_placed(tmp_path / "moved", config, (0.6, -0.4), (0.2, 0.1), offsets)
    here = measure_recording(open_recording(tmp_path / "here"))
    moved = measure_recording(open_recording(tmp_path / "moved"))
    rows = {(f["material"], f["name"]): f for f in compare_sides(here, moved).to_json()["figures"]}
    assert rows[("rigid", "footprint_offset_x_px")]["sim"] == pytest.approx(0.6 / config.mm_per_px, abs=1.5)
    assert rows[("rigid", "footprint_offset_y_px")]["sim"] == pytest.approx(-0.4 / config.pitch_y_mm, abs=1.5)
    assert rows[("rigid", "footprint_match")]["sim"] > 0.9
    match = rows[("rigid", "footprint_match")]
    assert not match["in_worst_ratio"] and match["reason"]
    itself = {(f["material"], f["name"]): f for f in compare_sides(here, here).to_json()["figures"]}
    assert itself[("rigid", "footprint_offset_x_px")]["sim"] == pytest.approx(0.0, abs=0.2)
    assert itself[("rigid", "footprint_match")]["sim"] == pytest.approx(1.0)
