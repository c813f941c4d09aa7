"""Which frames training uses: finite labels of the chosen kinds, optionally only frames that show
contact (plus the empty-trial frames that teach what no contact looks like)."""

from __future__ import annotations

from letac.datasets.records import FrameRecord
from letac.learning.data import select_frames


def test_contact_frames_only_drops_unseen_contact_frames_and_keeps_empty_ones() -> None:
    def rec(kind: str, contact: bool) -> FrameRecord:
        return FrameRecord("t", "m", 0, 10.0, 0.0, 9.0, 0.0, 0.0, contact, kind)  # type: ignore[arg-type]

    records = [rec("measured", True), rec("measured", False), rec("pseudo", False), rec("empty", False)]
    assert select_frames(records, range(4), ("measured", "pseudo", "empty")) == [0, 1, 2, 3]
    assert select_frames(records, range(4), ("measured", "pseudo", "empty"), contact_frames_only=True) == [
        0,
        3,
    ]
