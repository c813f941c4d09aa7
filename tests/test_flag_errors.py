"""Bad flag values are refused in one line that names the flag the user typed (never an internal
field such as ``trials_per_object`` or ``duration_s``), with exit status 2 and no output written."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest


@pytest.mark.parametrize(
    ("args", "flag", "internal"),
    [
        (["evaluate", "--trials", "0"], "--trials", "trials"),
        (["collect", "--trials", "0"], "--trials", "trials_per_object"),
        (["collect", "--workers", "-1"], "--workers", "workers"),
        (["evaluate", "--workers", "-2"], "--workers", "workers"),
        (
            ["run", "--sim", "--object", "tomato", "--controller", "pd", "--duration", "-1"],
            "--duration",
            "duration_s",
        ),
        (["sim", "episode", "--object", "tomato", "--duration", "0"], "--duration", "duration_s"),
        (["train", "--data", "nowhere", "--epochs", "0"], "--epochs", "epochs"),
    ],
)
def test_bad_flags_are_refused_in_the_users_words(
    args: list[str],
    flag: str,
    internal: str,
    tmp_path: Path,
    letac_cli: Callable[[list[str]], int],
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "out"
    assert letac_cli([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert flag in err
    if internal != flag.lstrip("-"):
        assert internal not in err
    assert not out.exists()
