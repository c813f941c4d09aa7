"""Ctrl-C on a real ``letac evaluate``: it stops within seconds, says how far it got, and the same
command resumes to exactly the results of an uninterrupted run."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

#: Three short trials (the collision experiment ends soon after the screwdriver is knocked out),
#: on a two-process pool: two in flight, one queued when the first finishes.
ARGS = (
    "evaluate",
    "--suite",
    "paper",
    "--experiments",
    "collision",
    "--controllers",
    "pd,open-loop,mpc",
    "--trials",
    "1",
    "--workers",
    "2",
)


def _letac(out: Path) -> list[str]:
    return [sys.executable, "-m", "letac.cli.main", *ARGS, "--out", str(out)]


def _trials(run: Path) -> dict[str, dict]:
    out = {}
    for path in sorted((run / "trials").glob("*.json")):
        result = json.loads(path.read_text())
        out[path.stem] = {"spec": result["spec"], "metrics": result["metrics"]}
    return out


def test_ctrl_c_stops_promptly_and_the_same_command_resumes(tmp_path: Path, ctrl_c_when) -> None:
    run = tmp_path / "run"
    code, err, took = ctrl_c_when(
        [*ARGS, "--out", str(run)], lambda: bool(list((run / "trials").glob("*.json")))
    )
    assert took < 5.0, f"took {took:.1f} s to stop"
    assert code == 130, err
    note = re.search(r"letac: interrupted: (\d+) of 3 trials done; rerun the same command to resume", err)
    assert note is not None, err
    assert "Traceback" not in err, err
    done = len(_trials(run))
    assert int(note.group(1)) == done and 1 <= done < 3

    again = subprocess.run(_letac(run), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    reference = tmp_path / "reference"
    whole = subprocess.run(_letac(reference), capture_output=True, text=True, timeout=300)
    assert whole.returncode == 0, whole.stderr
    assert len(_trials(run)) == 3
    assert _trials(run) == _trials(reference)
