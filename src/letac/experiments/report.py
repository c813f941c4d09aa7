"""Tables and figures of a suite run: results.json, summary.md, a self-contained report.html.

The daily-objects table is laid out as the paper's (objects across, controllers down; mean +-
std grip force after stabilisation, or the failure), with the paper's number under ours in every
cell. Success tables for shaking and collision likewise. Figures (gripper width and force vs time
per object and controller, tactile image strips at key moments) are embedded as base64 PNGs so
the HTML file stands alone.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from letac.config import atomic_write_bytes, atomic_write_text
from letac.experiments.differences import (
    KNOWN_GAPS_MD,
    Difference,
    find_differences,
    lowest_force_tally,
    paper_lowest_force_tally,
)
from letac.experiments.paper_reference import PAPER_DAILY_FORCE, PAPER_SUCCESS
from letac.physics.objects import ObjectSpec

__all__ = ["CellSummary", "SuiteSummary", "is_success_experiment", "summarise", "write_report"]


def is_success_experiment(experiment: str) -> bool:
    """Experiments reported as success counts (shaking, collision, the peeled egg); others as force tables."""
    return experiment in PAPER_SUCCESS or experiment == "egg"


@dataclass(frozen=True, slots=True)
class CellSummary:
    """Aggregate of the trials of one (experiment, object, controller)."""

    n_trials: int
    n_success: int
    force_mean_n: float
    force_std_n: float
    failures: dict[str, int]

    def text(self) -> str:
        """Cell text: force over successful trials, then failures if any."""
        parts = []
        if self.n_success:
            parts.append(f"{self.force_mean_n:.2f} ± {self.force_std_n:.2f} N")
        for kind, count in sorted(self.failures.items(), key=lambda kv: -kv[1]):
            parts.append(f"{kind} {count}/{self.n_trials}")
        return "; ".join(parts) if parts else "-"


@dataclass(frozen=True)
class SuiteSummary:
    """Per-cell aggregates keyed by (experiment, object, controller)."""

    cells: dict[tuple[str, str, str], CellSummary]
    controllers: tuple[str, ...]

    def objects(self, experiment: str) -> list[str]:
        """Objects of one experiment in first-seen order."""
        seen: dict[str, None] = {}
        for exp, obj, _ in self.cells:
            if exp == experiment:
                seen.setdefault(obj, None)
        return list(seen)

    def experiments(self) -> list[str]:
        """Experiments in first-seen order."""
        seen: dict[str, None] = {}
        for exp, _, _ in self.cells:
            seen.setdefault(exp, None)
        return list(seen)

    def lowest_force_controller(self, experiment: str, obj: str) -> str | None:
        """Controller with the lowest mean force among those that succeeded on every trial."""
        best, best_f = None, math.inf
        for ctrl in self.controllers:
            cell = self.cells.get((experiment, obj, ctrl))
            if cell and cell.n_success == cell.n_trials and cell.force_mean_n < best_f:
                best, best_f = ctrl, cell.force_mean_n
        return best

    def to_json(self) -> dict[str, Any]:
        """JSON-ready nested dict experiment -> object -> controller -> aggregate."""
        out: dict[str, Any] = defaultdict(lambda: defaultdict(dict))
        for (exp, obj, ctrl), c in self.cells.items():
            out[exp][obj][ctrl] = {
                "n_trials": c.n_trials,
                "n_success": c.n_success,
                "force_mean_n": None if math.isnan(c.force_mean_n) else round(c.force_mean_n, 4),
                "force_std_n": None if math.isnan(c.force_std_n) else round(c.force_std_n, 4),
                "failures": c.failures,
            }
        return json.loads(json.dumps(out))


def summarise(trials: list[dict[str, Any]], controllers: tuple[str, ...]) -> SuiteSummary:
    """Aggregate per-trial results (dicts with 'spec' and 'metrics') into cells.

    The force of a cell is the mean of its successful trials' mean forces; its std is the pooled
    within-trial std combined with the spread of the trial means (total std of all samples).
    """
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for t in trials:
        s = t["spec"]
        groups[(s["experiment"], s["object_name"], s["controller"])].append(t["metrics"])
    cells = {}
    for key, ms in groups.items():
        succeeded = [m for m in ms if m["success"]]
        ok = [m for m in succeeded if m["force_mean_n"] is not None]
        failures: dict[str, int] = defaultdict(int)
        for m in ms:
            if not m["success"]:
                failures[m["failure"]] += 1
            elif not m.get("settled", True):
                failures["not settled (held)"] += 1
        if ok:
            means = np.array([m["force_mean_n"] for m in ok])
            stds = np.array([m["force_std_n"] for m in ok])
            mean = float(means.mean())
            std = float(np.sqrt(np.mean(stds**2) + means.var()))
        else:
            mean = std = float("nan")
        cells[key] = CellSummary(len(ms), len(succeeded), mean, std, dict(failures))
    return SuiteSummary(cells=cells, controllers=controllers)


def _paper_daily_text(ctrl: str, obj: str) -> str:
    cell = PAPER_DAILY_FORCE.get(ctrl, {}).get(obj)
    return cell.text() if cell else "-"


def markdown_tables(summary: SuiteSummary) -> str:
    """The paper's tables in Markdown, ours with the paper's value in brackets."""
    lines: list[str] = []
    for exp in summary.experiments():
        objs = summary.objects(exp)
        if is_success_experiment(exp):
            lines.append(f"### {exp}: successes")
            lines.append("| controller | ours | paper |")
            lines.append("|---|---|---|")
            for ctrl in summary.controllers:
                c = summary.cells.get((exp, objs[0], ctrl))
                if c is None:
                    continue
                paper = PAPER_SUCCESS.get(exp, {}).get(ctrl)
                ptxt = f"{paper}/10" if paper is not None else "-"
                lines.append(f"| {ctrl} | {c.n_success}/{c.n_trials} ({c.text()}) | {ptxt} |")
            lines.append("")
            continue
        lines.append(f"### {exp}: grip force after stabilisation (ours [paper])")
        lines.append("| controller | " + " | ".join(objs) + " |")
        lines.append("|---" * (len(objs) + 1) + "|")
        for ctrl in summary.controllers:
            row = [ctrl]
            for obj in objs:
                c = summary.cells.get((exp, obj, ctrl))
                txt = c.text() if c else "-"
                if summary.lowest_force_controller(exp, obj) == ctrl:
                    txt = f"**{txt}**"
                row.append(f"{txt} [{_paper_daily_text(ctrl, obj)}]")
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines)


def _png_data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _figure_png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return buf.getvalue()


def trace_figures(run_dir: Path, summary: SuiteSummary) -> dict[str, bytes]:
    """Width and force vs time for trial 0 of every (experiment, object), one line per controller,
    and, where the run recorded them, the object's turn in the grasp and its slide along the pads
    (the obstacle's strike shaded); an x (a cross in the line's colour) marks where the object
    dropped, a bold X where it broke."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: dict[str, bytes] = {}
    for exp in summary.experiments():
        for obj in summary.objects(exp):
            traces: dict[str, dict[str, np.ndarray]] = {}
            for ctrl in summary.controllers:
                path = run_dir / "trials" / f"{exp}__{obj}__{ctrl}__00.npz"
                if path.is_file():
                    with np.load(path) as npz:
                        traces[ctrl] = {key: npz[key] for key in npz.files}
            if not traces:
                continue
            posed = any("rotation_deg" in tr for tr in traces.values())
            fig, axes = plt.subplots(4 if posed else 2, 1, figsize=(6.0, 7.6 if posed else 4.2), sharex=True)
            ax_w, ax_f = axes[0], axes[1]
            for ctrl, tr in traces.items():
                (line,) = ax_w.plot(tr["time_s"], tr["width_mm"], label=ctrl, lw=1.2)
                ax_f.plot(tr["time_s"], tr["force_n"], label=ctrl, lw=1.2)
                if "rotation_deg" in tr:
                    # the object's pose until it left the fingers (its fall after says nothing)
                    gone = tr["dropped"]
                    end = int(np.argmax(gone)) + 1 if gone.any() else len(gone)
                    t_held = tr["time_s"][:end]
                    axes[2].plot(t_held, tr["rotation_deg"][:end], lw=1.2, color=line.get_color())
                    axes[3].plot(t_held, tr["slip_z_mm"][:end], lw=1.2, color=line.get_color())
                    struck = tr["obstacle_force_n"][:end] > 0.0
                    if struck.any():
                        axes[3].fill_between(
                            t_held,
                            0,
                            1,
                            where=struck,
                            color=line.get_color(),
                            alpha=0.15,
                            transform=axes[3].get_xaxis_transform(),
                        )
                for key, marker in (("dropped", "x"), ("broken", "X")):
                    if key in tr and tr[key].any():  # runs before these marks lack them
                        k = int(np.argmax(tr[key]))
                        for ax, col in ((ax_w, "width_mm"), (ax_f, "force_n")):
                            ax.plot(tr["time_s"][k], tr[col][k], marker, ms=9, mew=2, color=line.get_color())
            ax_w.set_ylabel("width (mm)")
            ax_f.set_ylabel("grip force (N)")
            if posed:
                axes[2].set_ylabel("turn in grasp (deg)")
                axes[3].set_ylabel("slide, up (mm)\nshaded: obstacle")
            axes[-1].set_xlabel("time (s)")
            ax_w.set_title(f"{exp}: {obj}")
            ax_w.legend(fontsize=7, ncol=4)
            for ax in axes:
                ax.grid(alpha=0.3)
            figs[f"{exp}__{obj}"] = _figure_png(fig)
            plt.close(fig)
    return figs


#: What the tables' terms mean, shown once above them.
TERMS_TEXT = (
    "How to read the tables. A force cell is the simulator's true grip force after the width "
    "settles, mean ± std over the trials that held the object: the std pools the spread within "
    "each trial and between trials, so with one trial it is the spread within that trial alone. "
    "* / bold marks the lowest force among controllers that held every trial. 'drop k/n' and "
    "'broken k/n' count trials that lost or crushed the object (red cells); 'not settled (held) "
    "k/n' counts trials that held the object but whose width never settled, so their force is the "
    "mean over the second half of the contact instead. Grey values under each cell are the paper's "
    "(real hardware)."
)

#: Labels of the run settings in the report's settings table (others keep their key).
_SETTING_LABELS = {
    "suite": "suite",
    "trials": "trials per object and controller (--trials)",
    "seed": "base seed (--seed)",
    "controllers": "controllers",
    "experiments": "experiments",
    "objects": "objects",
    "checkpoint": "LeTac-MPC checkpoint",
    "objects_file": "extra objects (--objects-file)",
    "code_version": "letac code version",
    "n_trials": "trials run",
}


def _html_settings(settings: Mapping[str, Any]) -> str:
    """The run's settings as a two-column table (lists joined by commas, None as '-')."""
    rows = []
    for key, value in settings.items():
        if isinstance(value, list | tuple):
            text = ", ".join(str(v) for v in value) or "-"
        elif value is None:
            text = "-"
        elif isinstance(value, dict):
            text = json.dumps(value, sort_keys=True)
        else:
            text = str(value)
        label = _SETTING_LABELS.get(key, key)
        rows.append(f"<tr><th>{html.escape(label)}</th><td>{html.escape(text)}</td></tr>")
    return "<h2>Settings</h2><table class='settings'>" + "".join(rows) + "</table>"


def write_report(
    run_dir: Path,
    trials: list[dict[str, Any]],
    meta: dict[str, Any],
    *,
    objects: Mapping[str, ObjectSpec] | None = None,
    trajectories: Mapping[str, Any] | None = None,
) -> SuiteSummary:
    """Write results.json, summary.md and report.html into ``run_dir``; return the summary.

    ``objects`` (name -> spec) and ``trajectories`` (experiment -> arm trajectory) and
    ``meta["response"]`` (the LeTac-MPC model's response table, if measured) feed the evidence
    of the differences from the paper (:mod:`letac.experiments.differences`).
    """
    controllers = tuple(meta["controllers"])
    summary = summarise(trials, controllers)
    differences = find_differences(
        summary, trials, objects=objects, trajectories=trajectories, response=meta.get("response")
    )
    results = {
        "meta": meta,
        "summary": summary.to_json(),
        "differences": [d.to_json() for d in differences],
        "trials": trials,
    }
    atomic_write_text(run_dir / "results.json", json.dumps(results, indent=1, sort_keys=True))
    md = [
        f"# letac evaluation: suite `{meta['suite']}`",
        "",
        meta.get("notes_md", ""),
        "",
        markdown_tables(summary),
        differences_markdown(summary, differences),
    ]
    atomic_write_text(run_dir / "summary.md", "\n".join(md))

    figs = trace_figures(run_dir, summary)
    strips = sorted((run_dir / "strips").glob("*.png")) if (run_dir / "strips").is_dir() else []
    body = [f"<h1>letac evaluation: suite <code>{html.escape(meta['suite'])}</code></h1>"]
    settings = {k: v for k, v in meta.items() if k not in ("notes_md", "response")}
    body.append(_html_settings(settings))
    if meta.get("notes_md"):
        body.append(
            "<div class='notes'>"
            + "".join(f"<p>{html.escape(p)}</p>" for p in meta["notes_md"].split("\n\n"))
            + "</div>"
        )
    body.append(f"<div class='notes'><p>{html.escape(TERMS_TEXT)}</p></div>")
    body.append(_html_tables(summary))
    body.append(_html_differences(summary, differences))
    body.append("<h2>Gripper width and grip force (trial 0)</h2><div class='grid'>")
    for key, png in figs.items():
        exp, obj = key.split("__", 1)
        caption = (
            f"{exp}, {obj}: gripper width (top) and the simulator's true grip force (bottom) against "
            "time in trial 0, one line per controller; x: the object dropped, X: it broke."
        )
        body.append(
            f"<figure><img alt='{html.escape(key)}' src='{_png_data_uri(png)}'>"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    body.append(
        "</div><h2>Tactile image strips (contact, settled, peak load or last in contact, end)</h2>"
        "<div class='grid'>"
    )
    for p in strips:
        exp, obj, ctrl, k = [*p.stem.split("__"), "", "", "", ""][:4]
        caption = (
            f"{exp}, {obj}, {ctrl}, trial {k}: tactile frames at first contact, settling, peak load, end"
        )
        body.append(
            f"<figure><img alt='{html.escape(p.stem)}' src='{_png_data_uri(p.read_bytes())}'>"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    body.append("</div>")
    page = (
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>letac report</title>"
        "<style>body{font-family:sans-serif;margin:2em;max-width:1400px}table{border-collapse:collapse;"
        "margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;font-size:13px;text-align:center}"
        ".paper{color:#777;font-size:11px}.best{font-weight:bold}.fail{color:#c00}"
        ".grid{display:flex;flex-wrap:wrap;gap:12px}figure{margin:0}img{max-width:560px}"
        ".notes{background:#f6f6f6;padding:0.5em 1em}"
        ".settings td,.settings th{text-align:left}.diff td{text-align:left}</style></head><body>"
        + "\n".join(body)
        + "</body></html>"
    )
    atomic_write_bytes(run_dir / "report.html", page.encode("utf-8"))
    return summary


def _tally_sentence(summary: SuiteSummary) -> str | None:
    if "daily" not in summary.experiments() or "letac" not in summary.controllers:
        return None
    ours, n = lowest_force_tally(summary)
    paper, n_paper = paper_lowest_force_tally()
    return (
        f"LeTac-MPC has the lowest mean grip force (among controllers that held every trial) on "
        f"{ours} of {n} daily objects; in the paper on {paper} of {n_paper}."
    )


def differences_markdown(summary: SuiteSummary, differences: Sequence[Difference]) -> str:
    """The differences from the paper as a Markdown section (cell, ours, paper, evidence)."""
    lines = ["### Where we differ from the paper, and why", ""]
    tally = _tally_sentence(summary)
    if tally:
        lines += [tally, ""]
    if not differences:
        lines.append("No cell differs in kind from the paper's.")
    for d in differences:
        cell = f"{d.experiment} / {d.object_name} / {d.controller}"
        lines.append(f"- **{cell}**: {d.kind}: ours {d.ours}, paper {d.paper}.")
        lines += [f"  - {e}" for e in d.evidence]
    lines += ["", KNOWN_GAPS_MD, ""]
    return "\n".join(lines)


def _html_differences(summary: SuiteSummary, differences: Sequence[Difference]) -> str:
    out = ["<h2>Where we differ from the paper, and why</h2>"]
    tally = _tally_sentence(summary)
    if tally:
        out.append(f"<p>{html.escape(tally)}</p>")
    if not differences:
        out.append("<p>No cell differs in kind from the paper's.</p>")
    else:
        out.append(
            "<table class='diff'><tr><th>experiment</th><th>object</th><th>controller</th>"
            "<th>difference</th><th>ours</th><th>paper</th><th>measured evidence</th></tr>"
        )
        for d in differences:
            evidence = "".join(f"<li>{html.escape(e)}</li>" for e in d.evidence)
            out.append(
                f"<tr><td>{html.escape(d.experiment)}</td><td>{html.escape(d.object_name)}</td>"
                f"<td>{html.escape(d.controller)}</td><td>{html.escape(d.kind)}</td>"
                f"<td>{html.escape(d.ours)}</td><td>{html.escape(d.paper)}</td>"
                f"<td><ul>{evidence}</ul></td></tr>"
            )
        out.append("</table>")
    out.append(f"<p class='notes'>{html.escape(KNOWN_GAPS_MD)}</p>")
    return "\n".join(out)


def _html_tables(summary: SuiteSummary) -> str:
    out: list[str] = []
    for exp in summary.experiments():
        objs = summary.objects(exp)
        if is_success_experiment(exp):
            out.append(
                f"<h2>{html.escape(exp)}: successes ({html.escape(objs[0])})</h2><table>"
                "<tr><th>controller</th><th>ours</th><th>paper</th><th>details</th></tr>"
            )
            for ctrl in summary.controllers:
                c = summary.cells.get((exp, objs[0], ctrl))
                if c is None:
                    continue
                paper = PAPER_SUCCESS.get(exp, {}).get(ctrl)
                out.append(
                    f"<tr><td>{ctrl}</td><td>{c.n_success}/{c.n_trials}</td>"
                    f"<td>{'-' if paper is None else f'{paper}/10'}</td>"
                    f"<td>{html.escape(c.text())}</td></tr>"
                )
            out.append("</table>")
            continue
        out.append(
            f"<h2>{html.escape(exp)}: grip force after stabilisation</h2><table><tr><th></th>"
            + "".join(f"<th>{html.escape(o)}</th>" for o in objs)
            + "</tr>"
        )
        for ctrl in summary.controllers:
            out.append(f"<tr><th>{html.escape(ctrl)}</th>")
            for obj in objs:
                c = summary.cells.get((exp, obj, ctrl))
                cls = []
                if c and c.n_success < c.n_trials:
                    cls.append("fail")
                if summary.lowest_force_controller(exp, obj) == ctrl:
                    cls.append("best")
                txt = html.escape(c.text()) if c else "-"
                out.append(
                    f"<td class='{' '.join(cls)}'>{txt}<div class='paper'>paper: "
                    f"{html.escape(_paper_daily_text(ctrl, obj))}</div></td>"
                )
            out.append("</tr>")
        out.append("</table>")
    return "\n".join(out)
