"""Saving and loading episode records.

Layout of an episode folder (every file written atomically: temp file + rename):

    ticks.jsonl    one JSON object per tick (the fields of letac.runtime.loop.TickRecord; NaN and
                   inf written as null; ``plan``: the MPC's planned widths/speeds/accelerations
                   over its horizon, its QP status and active bounds, or null)
    episode.json   summary (controller, rate, counts, timings, final state, the caught errors with
                   their tracebacks) plus ``meta`` (the
                   resolved configs, seed, object, trajectory, ...)

An existing folder holding either file is refused unless ``force`` is set.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from letac.config import atomic_write_text
from letac.errors import DataError
from letac.outputs import claim_output_files
from letac.runtime.incidents import Incident
from letac.runtime.loop import EpisodeRecord, TickRecord
from letac.types import PlannedTrajectory

__all__ = ["EPISODE_FILES", "json_ready", "load_episode", "save_episode"]

EPISODE_FILES = ("ticks.jsonl", "episode.json")


def json_ready(value: Any) -> Any:
    """Plain JSON data: non-finite floats -> None, numpy scalars -> Python, tuples -> lists."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        x = float(value)
        return x if math.isfinite(x) else None
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    return value


def save_episode(episode: EpisodeRecord, out_dir: str | Path, *, force: bool = False) -> list[Path]:
    """Write ``ticks.jsonl`` and ``episode.json`` into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    claim_output_files(*(out / name for name in EPISODE_FILES), force=force)
    lines = [
        json.dumps(json_ready(dataclasses.asdict(t)), allow_nan=False, separators=(",", ":"))
        for t in episode.ticks
    ]
    ticks_path = out / "ticks.jsonl"
    episode_path = out / "episode.json"
    atomic_write_text(ticks_path, "\n".join(lines) + ("\n" if lines else ""))
    atomic_write_text(
        episode_path, json.dumps(json_ready(episode.summary()), indent=2, allow_nan=False) + "\n"
    )
    return [ticks_path, episode_path]


def _plan_from_json(v: Any) -> PlannedTrajectory | None:
    """A tick's ``plan`` object back (None where the tick had none)."""
    if not isinstance(v, dict):
        return None

    def floats(key: str) -> tuple[float, ...]:
        return tuple(math.nan if x is None else float(x) for x in v.get(key) or ())

    return PlannedTrajectory(
        dt_s=math.nan if v.get("dt_s") is None else float(v["dt_s"]),
        widths_mm=floats("widths_mm"),
        speeds_mm_s=floats("speeds_mm_s"),
        accels_mm_s2=floats("accels_mm_s2"),
        status=str(v.get("status", "")),
        active_bounds=tuple(str(b) for b in v.get("active_bounds") or ()),
    )


def _tick_from_json(row: dict[str, Any]) -> TickRecord:
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(TickRecord):
        v = row.get(f.name)
        if f.name == "events":
            kwargs[f.name] = tuple(v or ())
        elif f.name == "plan":
            kwargs[f.name] = _plan_from_json(v)
        elif f.name in ("diagnostics", "world"):
            kwargs[f.name] = {k: (math.nan if x is None else float(x)) for k, x in (v or {}).items()}
        elif f.name in ("tick", "frame_seq"):
            kwargs[f.name] = int(v) if v is not None else -1
        elif f.name in ("features_valid", "held"):
            kwargs[f.name] = bool(v)
        else:
            kwargs[f.name] = math.nan if v is None else float(v)
    return TickRecord(**kwargs)


def load_episode(out_dir: str | Path) -> EpisodeRecord:
    """Read an episode folder written by :func:`save_episode` (frames are not stored)."""
    out = Path(out_dir)
    try:
        summary = json.loads((out / "episode.json").read_text())
        rows = [json.loads(line) for line in (out / "ticks.jsonl").read_text().splitlines() if line.strip()]
    except FileNotFoundError as exc:
        raise DataError(
            f"{exc.filename}: missing; is {out} an episode folder written by `letac run`?"
        ) from None
    except json.JSONDecodeError as exc:
        raise DataError(f"{out}: malformed episode file ({exc}); rerun the episode") from None
    known = {
        "controller",
        "rate_hz",
        "duration_s",
        "ticks",
        "event_counts",
        "deadline_misses",
        "compute_overruns",
        "tick_ms_p50",
        "tick_ms_p99",
        "final_width_mm",
        "final_force_n",
        "final_world",
        "errors",
    }
    return EpisodeRecord(
        controller=str(summary["controller"]),
        rate_hz=float(summary["rate_hz"]),
        duration_s=float(summary["duration_s"]),
        ticks=[_tick_from_json(r) for r in rows],
        event_counts={str(k): int(v) for k, v in summary.get("event_counts", {}).items()},
        deadline_misses=int(summary.get("deadline_misses", 0)),
        compute_overruns=int(summary.get("compute_overruns", 0)),
        errors=[Incident.from_json(e) for e in summary.get("errors", []) if isinstance(e, dict)],
        meta={k: v for k, v in summary.items() if k not in known},
    )
