"""``letac sensor ...``: measuring a tactile sensor's appearance.

``letac sensor compare --real DIR --sim DIR`` measures both recordings (either data format) with
:mod:`letac.sensor.compare` and prints the figures side by side per material with their ratios
and the worst deviation; ``--out DIR`` also writes ``fidelity.json`` and ``montage.png`` there.
Each command of the group is one function registered in :func:`register`; add new ones there.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import WorkersOption
from letac.outputs import claim_output_files

__all__ = ["FIDELITY_JSON", "MONTAGE_PNG", "register"]

FIDELITY_JSON = "fidelity.json"
MONTAGE_PNG = "montage.png"


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def _print_table(report: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=140)
    console.print(f"real: {report['real']['path']} ({report['real']['format']})")
    console.print(f"sim:  {report['sim']['path']} ({report['sim']['format']})")
    table = Table("material", "figure", "unit", "real", "sim", "sim/real", "deviation", "note")
    for f in report["figures"]:
        note = f["reason"] if f["reason"] else ("" if f["in_worst_ratio"] else "not in worst")
        table.add_row(
            f["material"] or "-",
            f["name"],
            f["unit"],
            _fmt(f["real"]),
            _fmt(f["sim"]),
            _fmt(f["ratio"]),
            _fmt(f["deviation"]),
            note,
        )
    console.print(table)
    for side in ("real", "sim"):
        for note in report[side]["notes"]:
            console.print(f"{side}: {note}")
    worst = report["worst_ratio"]
    console.print(
        f"worst_ratio {_fmt(worst)} ({report['worst_figure']})"
        + (f": {report['worst_ratio_note']}" if report["worst_ratio_note"] else "")
    )


def _compare(
    real: Annotated[Path, typer.Option("--real", help="Real recording (authors' folders or a letac store).")],
    sim: Annotated[Path, typer.Option("--sim", help="Simulated recording (a `letac collect` store).")],
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object instead of the table.")
    ] = False,
    out: Annotated[
        Path | None, typer.Option("--out", help=f"Folder for {FIDELITY_JSON} and {MONTAGE_PNG}.")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing files in --out.")] = False,
    max_trials: Annotated[
        int,
        typer.Option(
            "--max-trials-per-material",
            help="Contact trials measured per material (and no-contact trials per sensor), evenly spread.",
        ),
    ] = 20,
) -> None:
    """Real vs simulated sensor: lattice, noise, marker shift, imprint, brightness, squeeze window."""
    from letac.config import atomic_write_text
    from letac.errors import InputError
    from letac.sensor.compare import CompareOptions, compare_sides, fidelity_montage, measure_recording
    from letac.sensor.recording import open_recording
    from letac.tactile.inspect import write_png

    if max_trials < 1:
        raise InputError(f"--max-trials-per-material must be >= 1, got {max_trials}")
    options = CompareOptions(max_trials_per_material=max_trials)
    json_path = png_path = None
    if out is not None:
        json_path, png_path = out / FIDELITY_JSON, out / MONTAGE_PNG
        claim_output_files(json_path, png_path, force=force)

    def say(side: str) -> Any:
        return lambda msg: print(f"{side}: {msg}", file=sys.stderr)

    real_side = measure_recording(open_recording(real), options, progress=say("real"))
    sim_side = measure_recording(open_recording(sim), options, progress=say("sim"))
    report = compare_sides(real_side, sim_side)
    payload = report.to_json()
    payload["options"] = {"max_trials_per_material": max_trials}
    if json_path is not None and png_path is not None:
        payload["montage"] = str(png_path)
        write_png(png_path, fidelity_montage(report), force=force)
        atomic_write_text(json_path, json.dumps(payload, indent=1) + "\n")
    if as_json:
        print(json.dumps(payload))
    else:
        _print_table(payload)
        if json_path is not None:
            print(f"wrote {json_path} and {png_path}")


def _calibrate(
    data: Annotated[
        Path, typer.Option("--data", help="The sensor's recording: authors' folders or a letac store.")
    ],
    out: Annotated[Path, typer.Option("--out", help="Profile TOML to write (NAME.bank.npz goes beside it).")],
    name: Annotated[
        str | None, typer.Option("--name", help="Profile name (default: the file's stem).")
    ] = None,
    recordings: Annotated[
        int, typer.Option("--recordings", help="No-contact recordings kept in the bank.")
    ] = 12,
    marker_pitch_mm: Annotated[
        float, typer.Option("--marker-pitch-mm", help="The gel's marker pitch (GelSight Mini: 1.42 mm).")
    ] = 1.42,
    iterations: Annotated[
        int, typer.Option("--iterations", help="Rounds of the simulator-in-the-loop gain fit (0: gains 1).")
    ] = 2,
    sim_trials: Annotated[
        int, typer.Option("--sim-trials", help="Simulated trials per training block in each round.")
    ] = 8,
    measure_trials: Annotated[
        int,
        typer.Option(
            "--measure-trials",
            help="Trials per material measured on each side (more: a steadier choice of pad).",
        ),
    ] = 12,
    workers: WorkersOption = 0,
    dome_mm: Annotated[
        list[float] | None,
        typer.Option(
            "--dome-mm",
            help="Candidate radius of a domed gel pad, mm (0: flat; repeat to try several, the best "
            "fit is kept). Default: flat.",
        ),
    ] = None,
    bulge_mm: Annotated[
        list[float] | None,
        typer.Option(
            "--bulge-sigma-mm",
            help="Candidate width of the gel's bulge field, mm (repeat to try several with each dome; "
            "the best fit is kept). Default: the renderer's.",
        ),
    ] = None,
    gel_thickness_mm: Annotated[
        list[float] | None,
        typer.Option(
            "--gel-thickness-mm",
            help="Candidate thickness of the gel layer, mm (repeat to try several with each dome; the "
            "best fit is kept). Default: 2.5 mm, a typical GelSight gel.",
        ),
    ] = None,
    gel_layer: Annotated[
        list[str] | None,
        typer.Option(
            "--gel-layer",
            help="Candidate thin-layer law of the pad: winkler or incompressible (repeat to try both "
            "with each dome; the best fit is kept). Default: winkler.",
        ),
    ] = None,
    square_pixels: Annotated[
        bool,
        typer.Option(
            "--square-pixels/--lattice-pixels",
            help="Square pixels (pitch from the lattice's x spacing) or the pitch per axis from the lattice.",
        ),
    ] = True,
    colour_response: Annotated[
        bool,
        typer.Option(
            "--colour-response/--light-ring",
            help="On a domed pad, fit the colour response to slope inside the rigid block's imprint "
            "(one light per channel), or scale the synthetic light ring by a shading gain.",
        ),
    ] = True,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing profile.")] = False,
) -> None:
    """Fit a sensor profile (background bank, lattice, noise, JPEG, darkening, gains) to real frames."""
    from letac.collect.calibrate import CalibrationOptions, calibrate_profile
    from letac.errors import ConfigError
    from letac.tactile.render.profile import bank_path, save_profile

    if out.suffix != ".toml":
        raise ConfigError(f"--out {out} must name a .toml file (the bank is written beside it)")
    claim_output_files(out, bank_path(out), force=force)
    options = CalibrationOptions(
        recordings=recordings,
        marker_pitch_mm=marker_pitch_mm,
        iterations=iterations,
        sim_trials_per_material=sim_trials,
        measure_trials_per_material=measure_trials,
        workers=workers,
        square_pixels=square_pixels,
        dome_candidates_mm=tuple(dome_mm) if dome_mm else (0.0,),
        bulge_sigma_candidates_mm=tuple(bulge_mm) if bulge_mm else (),
        gel_layers=tuple(gel_layer) if gel_layer else ("winkler",),
        gel_thickness_candidates_mm=tuple(gel_thickness_mm) if gel_thickness_mm else (),
        fit_colour_response=colour_response,
    )
    result = calibrate_profile(data, name or out.stem, options, progress=lambda m: print(m, file=sys.stderr))
    save_profile(out, result.profile, result.bank)
    prof = result.profile
    print(
        f"wrote {out} and {bank_path(out).name}: {prof.width_px}x{prof.height_px} px, "
        f"{prof.mm_per_px:.4f} x {prof.mm_per_px_y:.4f} mm/px, {len(result.bank.groups)} recordings, "
        f"JPEG quality {prof.jpeg_quality}, marker gain {prof.marker_gain:.3f}, "
        + (
            f"shading gain {prof.shading_gain[0]:.3f}, "
            if prof.colour_response_dn is None
            else "colour response "
            + " / ".join(
                f"{c} ({x:+.0f}, {y:+.0f})" for c, (x, y) in zip("RGB", prof.colour_response_dn, strict=True)
            )
            + " DN per unit slope, "
        )
        + ("flat pad" if prof.gel_dome_radius_mm is None else f"domed pad R {prof.gel_dome_radius_mm:g} mm")
        + f" ({prof.gel_layer} layer"
        + ("" if prof.gel_thickness_mm is None else f", {prof.gel_thickness_mm:g} mm thick")
        + ")"
        + (
            " (largest deviation per candidate: "
            + ", ".join(f"{label} {score:.2f}" for label, score in result.candidate_scores.items())
            + ")"
            if result.candidate_scores
            else ""
        )
    )


def _fit_rig(
    data: Annotated[
        Path, typer.Option("--data", help="The real rig's recording: authors' folders or a letac store.")
    ],
    config: Annotated[
        Path,
        typer.Option("--config", help="Collection config TOML to fit (it must render on a sensor profile)."),
    ],
    out: Annotated[
        Path, typer.Option("--out", help="Collection config TOML to write, the fitted placement in it.")
    ],
    iterations: Annotated[int, typer.Option("--iterations", help="Rounds of collect, measure, move.")] = 3,
    sim_trials: Annotated[
        int, typer.Option("--sim-trials", help="Simulated trials per block in each round.")
    ] = 24,
    measure_trials: Annotated[
        int, typer.Option("--measure-trials", help="Trials per material measured on each side.")
    ] = 24,
    workers: WorkersOption = 0,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing config.")] = False,
) -> None:
    """Fit where the rig places each block on the pad and how it rolls under the load to real frames."""
    from letac.collect.config import load_collection_config
    from letac.collect.rig_fit import fit_rig
    from letac.config import atomic_write_text, dump_toml
    from letac.errors import ConfigError

    if out.suffix != ".toml":
        raise ConfigError(f"--out {out} must name a .toml file")
    claim_output_files(out, force=force)
    given = load_collection_config(config)
    fitted, history = fit_rig(
        data,
        given,
        iterations=iterations,
        trials_per_object=sim_trials,
        measure_trials_per_material=measure_trials,
        workers=workers,
        progress=lambda m: print(m, file=sys.stderr),
    )
    header = (
        f"# {config.name} with the rig's per-block placement fitted to {data} by `letac sensor fit-rig`\n"
        f"# ({iterations} rounds of {sim_trials} trials per block).\n"
    )
    atomic_write_text(out, header + dump_toml(fitted))
    last = history[-1] if history else {}
    print(
        f"wrote {out}: "
        + "; ".join(
            f"{obj} centre ({r['contact_centre_mm'][0][0] / 2 + r['contact_centre_mm'][0][1] / 2:+.2f}, "
            f"{r['contact_centre_mm'][1][0] / 2 + r['contact_centre_mm'][1][1] / 2:+.2f}) mm, rolling "
            f"({r['rolling_compliance_mm_per_n'][0]:.2f}, {r['rolling_compliance_mm_per_n'][1]:.2f}) mm/N"
            for obj, r in last.items()
        )
    )


def register(groups: CliGroups) -> None:
    """Add the ``letac sensor`` commands."""
    groups.sensor.command("compare")(_compare)
    groups.sensor.command("calibrate")(_calibrate)
    groups.sensor.command("fit-rig")(_fit_rig)
