"""CLI commands (placeholder module until its owner fills it in)."""

from __future__ import annotations

from letac.cli.main import CliGroups


def register(groups: CliGroups) -> None:
    """Add this module's commands to the CLI groups."""
    del groups
