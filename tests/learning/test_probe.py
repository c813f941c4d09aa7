"""The frequency probe: its two parts add up to the frame, and on real data layouts it answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest_helpers import write_authors_folder

from letac.errors import InputError
from letac.learning.probe import ProbeOptions, frequency_parts, frequency_probe
from letac.learning.runtime import shipped_checkpoint


def test_the_smooth_and_fine_parts_add_up_to_the_frame() -> None:
    """low_only + high_only - R = I (within the rounding of both parts), and a frame that is
    the no-contact view splits into itself twice."""
    rng = np.random.default_rng(0)
    reference = rng.uniform(60, 180, (40, 56, 3))
    frame = np.clip(reference + rng.normal(0, 20, reference.shape), 0, 255).astype(np.uint8)
    low, high = frequency_parts(frame, reference, 3.0)
    rebuilt = low.astype(np.float64) + high.astype(np.float64) - reference
    assert np.abs(rebuilt - frame).max() <= 1.0 + 1e-9
    ref_u8 = np.rint(reference).astype(np.uint8)
    low_r, high_r = frequency_parts(ref_u8, ref_u8.astype(np.float64), 3.0)
    assert np.abs(low_r.astype(int) - ref_u8).max() <= 1 and np.abs(high_r.astype(int) - ref_u8).max() <= 1
    # the fine part keeps the frame's detail: its difference from the reference is high-pass
    fine_offset = abs(float((high.astype(np.float64) - reference).mean()))
    assert fine_offset < abs(float((frame - reference).mean())) + 1.0
    with pytest.raises(InputError, match="size"):
        frequency_parts(frame, reference[:-1], 3.0)
    with pytest.raises(InputError, match="sigma"):
        ProbeOptions(sigma_px=0.0)


def test_the_probe_answers_per_material_on_an_authors_folder(tmp_path: Path) -> None:
    folder = write_authors_folder(tmp_path / "dev", n_trials=4)
    out = frequency_probe(folder, shipped_checkpoint("letac-real-dev"), ProbeOptions(frames_per_material=5))
    assert set(out["materials"]) == {"gel", "soft_rubber"}
    for m in out["materials"].values():
        assert m["frames"] == 5
        for key in ("truth_travel_mm", "original_mm", "low_only_mm", "high_only_mm", "no_contact_mm"):
            assert np.isfinite(m[key])
    again = frequency_probe(folder, shipped_checkpoint("letac-real-dev"), ProbeOptions(frames_per_material=5))
    assert again == out  # seeded
