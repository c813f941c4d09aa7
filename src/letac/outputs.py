"""The one rule for outputs letac writes: what ``--force`` may replace.

``letac collect``, ``letac evaluate``, ``letac demo`` and ``letac dataset import-letac`` each
write a folder of their own kind (a data set store, a run folder). A folder that already holds
something is only ever replaced when it is one letac made of that kind and the user passed
``--force``; any other non-empty folder (a user's notes, a source tree, the working directory)
is refused with a one-line error and left untouched. Each kind says what "made by letac" means
through its ``is_ours`` test (the store's root ``zarr.json``, the run folder's ``run.json``);
this module owns the decision and the deletion, so every command follows the same rule.

A single output file (a plot, a profile, a checkpoint, a video) follows the simpler rule of
:func:`claim_output_files`: absent, it may be written; present, only with ``--force``; a folder
in its place is refused. Every writer then replaces the file atomically (temporary name and
rename), so a refused or interrupted write leaves the old file as it was.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

from letac.errors import DataError

__all__ = ["claim_output_dir", "claim_output_files"]


def claim_output_dir(
    path: str | os.PathLike[str],
    *,
    force: bool,
    is_ours: Callable[[Path], bool],
    what: str,
    flag: str = "--out",
) -> bool:
    """Make ``path`` usable as an output folder of kind ``what``; True when one of ours remains.

    - absent or an empty folder: nothing to do, returns False;
    - a file, or a non-empty folder ``is_ours`` does not recognise: :class:`DataError` (never
      deleted, with or without ``force``);
    - ours and ``force``: deleted (unless it is or holds the current working directory, which is
      refused), returns False;
    - ours without ``force``: left as it is, returns True (the caller resumes it or refuses).

    ``flag`` is the option or argument the user named the folder with, for the messages.
    """
    p = Path(path)
    if not p.exists():
        return False
    if not p.is_dir():
        raise DataError(f"{p} is a file, not a folder; choose another {flag}")
    if not any(p.iterdir()):
        return False
    if not is_ours(p):
        raise DataError(
            f"{p} exists and is not a {what} (--force only replaces one letac made); "
            f"choose another {flag} or empty the folder yourself"
        )
    if not force:
        return True
    here = Path.cwd().resolve()
    target = p.resolve()
    if here == target or target in here.parents:
        raise DataError(f"{p} is (or holds) the current folder; choose another {flag} or cd out of it")
    shutil.rmtree(target)
    return False


def claim_output_files(*paths: str | os.PathLike[str], force: bool, flag: str = "--out") -> None:
    """Check that each of ``paths`` may be written as an output file; raise otherwise.

    - absent: fine;
    - a folder: :class:`DataError` (a file is never written over a folder, with or without
      ``force``);
    - a file without ``force``: :class:`DataError` naming ``--force`` and ``flag``, the option
      the user named it with (the first such path);
    - a file with ``force``: fine (the writer replaces it atomically).
    """
    for path in paths:
        p = Path(path)
        if p.is_dir():
            raise DataError(f"{p} is a folder, not a file; choose another {flag}")
        if p.exists() and not force:
            raise DataError(f"{p} exists; pass --force to overwrite it or choose another {flag}")
