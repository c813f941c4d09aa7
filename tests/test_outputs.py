"""What --force may replace: only an output folder letac made (letac.outputs.claim_output_dir), and
an existing output file only with --force, never a folder in its place (claim_output_files)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from letac.errors import DataError
from letac.outputs import claim_output_dir, claim_output_files


def marked(path: Path) -> bool:
    """The test's own kind of folder: one holding ``made-by-letac``."""
    return (path / "made-by-letac").is_file()


def test_absent_and_empty_folders_are_free(tmp_path: Path) -> None:
    assert claim_output_dir(tmp_path / "new", force=False, is_ours=marked, what="thing") is False
    assert claim_output_dir(tmp_path, force=True, is_ours=marked, what="thing") is False
    assert tmp_path.is_dir()


def test_a_users_folder_is_refused_with_and_without_force(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    for force in (False, True):
        with pytest.raises(DataError, match="is not a thing") as info:
            claim_output_dir(tmp_path, force=force, is_ours=marked, what="thing")
        assert "\n" not in str(info.value) and "--force to" not in str(info.value)
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_a_file_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("x")
    with pytest.raises(DataError, match="is a file"):
        claim_output_dir(f, force=True, is_ours=marked, what="thing", flag="DST")
    assert f.read_text() == "x"


def test_ours_is_kept_without_force_and_replaced_with_it(tmp_path: Path) -> None:
    (tmp_path / "made-by-letac").write_text("")
    (tmp_path / "old.json").write_text("{}")
    assert claim_output_dir(tmp_path, force=False, is_ours=marked, what="thing") is True
    assert (tmp_path / "old.json").is_file()
    assert claim_output_dir(tmp_path, force=True, is_ours=marked, what="thing") is False
    assert not tmp_path.exists()


def test_the_current_folder_is_never_deleted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = tmp_path / "run"
    (run / "sub").mkdir(parents=True)
    (run / "made-by-letac").write_text("")
    monkeypatch.chdir(run)
    with pytest.raises(DataError, match="current folder"):
        claim_output_dir(Path("."), force=True, is_ours=marked, what="thing")
    monkeypatch.chdir(run / "sub")
    with pytest.raises(DataError, match="current folder"):
        claim_output_dir(run, force=True, is_ours=marked, what="thing")
    assert (run / "made-by-letac").is_file()


def letac(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "letac.cli.main", *args], capture_output=True, text=True, timeout=300, cwd=cwd
    )


@pytest.mark.parametrize(
    "args",
    [
        ("evaluate", "--suite", "demo", "--controllers", "pd", "--trials", "1", "--out", "mine", "--force"),
        ("demo", "--out", "mine", "--force"),
        ("demo", "--out", ".", "--force"),
    ],
    ids=["evaluate", "demo", "demo-dot"],
)
def test_cli_force_refuses_a_users_folder(tmp_path: Path, args: tuple[str, ...]) -> None:
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes")
    cwd = mine if "." in args else tmp_path
    out = letac(cwd, *args)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "is not a letac run folder" in lines[0], out.stderr
    assert (mine / "notes.txt").read_text() == "my notes"
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_an_output_file_is_written_over_only_with_force(tmp_path: Path) -> None:
    new, old = tmp_path / "new.png", tmp_path / "old.png"
    old.write_bytes(b"the user's picture")
    claim_output_files(new, force=False)  # absent: fine
    with pytest.raises(DataError) as info:
        claim_output_files(new, old, force=False, flag="--plot")
    message = str(info.value)
    assert "\n" not in message and str(old) in message and "--force" in message and "--plot" in message
    claim_output_files(new, old, force=True)
    assert old.read_bytes() == b"the user's picture"  # the check never touches a file


def test_a_folder_is_never_taken_for_an_output_file(tmp_path: Path) -> None:
    folder = tmp_path / "plot.png"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine")
    for force in (False, True):
        with pytest.raises(DataError, match="is a folder, not a file; choose another --out"):
            claim_output_files(folder, force=force)
    assert (folder / "notes.txt").read_text() == "mine"
