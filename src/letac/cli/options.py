"""Options several commands share, defined once so each flag means one thing across the CLI.

- ``--objects NAMES``: comma-separated catalogue object names (``rigid_block,tomato``), which
  the command runs on; never a file.
- ``--objects-file FILE``: an objects TOML (schema in docs/physics.md, e.g. from
  ``letac sim objects``) whose objects join the catalogue.
- ``--sensor-profile PROFILE``: a sensor profile TOML (``letac sensor calibrate``) or
  ``default`` (the shipped one, the authors' GelSight); the simulated sensor renders on it.
- ``--workers N``: processes; 0 = one per CPU (the default), 1 = serial in this process
  (:func:`letac.parallel.resolve_workers`).
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

from letac.errors import ConfigError, InputError

__all__ = ["ObjectsFileOption", "SensorProfileOption", "WorkersOption", "in_flag_words", "split_names"]

#: ``--objects-file FILE``: extra objects, the same on every command that has it.
ObjectsFileOption = Annotated[
    Path | None,
    typer.Option(
        "--objects-file",
        help="Objects TOML (schema: docs/physics.md; e.g. from `letac sim objects`) adding objects.",
    ),
]

#: ``--sensor-profile PROFILE``: render on a real sensor's profile (docs/sensor.md).
SensorProfileOption = Annotated[
    str | None,
    typer.Option(
        "--sensor-profile",
        help="Render on a real sensor's profile: a TOML from `letac sensor calibrate`, or 'default'.",
    ),
]

#: ``--workers N``: the same meaning on every command that runs a pool.
WorkersOption = Annotated[
    int,
    typer.Option("--workers", help="Processes: 0 = one per CPU (default), 1 = serial, N = N."),
]


def split_names(values: str | Sequence[str] | None, flag: str) -> tuple[str, ...] | None:
    """Names from a comma-separated option (repeatable): ``a,b`` or ``--flag a --flag b``.

    None when the option was not given. A value that names a file (``x.toml``) is refused
    with a hint: name lists and files have separate flags (``--objects`` / ``--objects-file``).
    """
    if values is None:
        return None
    items = [values] if isinstance(values, str) else list(values)
    names = tuple(dict.fromkeys(n.strip() for item in items for n in item.split(",") if n.strip()))
    if not names:
        raise InputError(f"{flag} is empty; give comma-separated names, e.g. {flag} a,b")
    for name in names:
        if name.endswith(".toml") or "/" in name or "\\" in name:
            hint = " --objects-file" if flag == "--objects" else " the option for files"
            raise InputError(f"{flag} takes names, not a file ({name}); pass the file with{hint}")
    return names


@contextmanager
def in_flag_words(**flags: str) -> Iterator[None]:
    """Re-word config and input errors raised inside the block in the user's terms: each config field name
    (``trials_per_object="--trials"``) becomes the flag that sets it. Wrap only the code that
    builds configs from the flags, so no other message is touched."""
    try:
        yield
    except (ConfigError, InputError) as exc:
        msg = str(exc)
        for field, flag in flags.items():
            msg = re.sub(rf"(?<![\w-]){re.escape(field)}(?![\w-])", flag, msg)
        raise type(exc)(msg) from None
