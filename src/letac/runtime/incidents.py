"""What went wrong during an episode, with the traceback: the loop and the watchdog catch every
exception from devices, perception and the controller (a tick must never crash), so the caught
exception is kept here instead of being thrown away.

The first :data:`KEPT_PER_KIND` incidents of each kind keep their message and traceback (so a link
that fails on every tick for an hour does not fill the memory); the episode's ``event_counts``
count them all.
"""

from __future__ import annotations

import traceback
from collections import Counter
from dataclasses import dataclass

__all__ = ["KEPT_PER_KIND", "Incident", "IncidentLog"]

KEPT_PER_KIND = 5


@dataclass(frozen=True, slots=True)
class Incident:
    """One caught exception: the event kind (e.g. ``gripper_command_error``), the tick it happened
    in (-1: before the first tick), ``repr`` of the exception and its formatted traceback."""

    kind: str
    tick: int
    message: str
    traceback: str

    def to_json(self) -> dict[str, object]:
        """A JSON-ready mapping (the episode summary's ``errors`` list)."""
        return {"kind": self.kind, "tick": self.tick, "message": self.message, "traceback": self.traceback}

    @classmethod
    def from_json(cls, row: dict[str, object]) -> Incident:
        """The inverse of :meth:`to_json`."""
        tick = row.get("tick", -1)
        return cls(
            kind=str(row.get("kind", "")),
            tick=int(tick) if isinstance(tick, int | float) else -1,
            message=str(row.get("message", "")),
            traceback=str(row.get("traceback", "")),
        )


class IncidentLog:
    """The first :data:`KEPT_PER_KIND` incidents of each kind, with tracebacks.

    ``tick`` is the tick incidents are recorded under; the loop that owns the log sets it.
    """

    def __init__(self) -> None:
        self._seen: Counter[str] = Counter()  # incidents recorded per kind, kept or not
        self.kept: list[Incident] = []
        self.tick = -1

    def clear(self) -> None:
        """Forget everything (a new episode)."""
        self._seen.clear()
        self.kept.clear()
        self.tick = -1

    def record(self, kind: str, exc: BaseException) -> None:
        """Keep ``exc`` under ``kind`` with its traceback unless KEPT_PER_KIND of that kind are kept."""
        self._seen[kind] += 1
        if self._seen[kind] <= KEPT_PER_KIND:
            text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
            self.kept.append(Incident(kind=kind, tick=self.tick, message=repr(exc), traceback=text))
