"""The cue probe: each pair of parts adds up to the frame, the motion split follows a known shift, and
on real data layouts it answers."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest_helpers import write_authors_folder

from letac.errors import InputError
from letac.learning.probe import (
    ProbeOptions,
    colour_transforms,
    cue_probe,
    displacement_field,
    frequency_parts,
    motion_parts,
)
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


def test_the_displacement_field_is_exact_for_an_affine_motion_and_nearest_outside() -> None:
    """Linear interpolation between markers reproduces an affine field exactly inside their hull;
    outside it each pixel takes its nearest marker's displacement."""
    gx, gy = np.meshgrid(np.arange(20.0, 61.0, 10.0), np.arange(10.0, 41.0, 10.0))
    ref = np.stack([gx.ravel(), gy.ravel()], axis=1)
    disp = np.stack([0.5 + 0.01 * ref[:, 0] - 0.02 * ref[:, 1], -0.3 + 0.015 * ref[:, 1]], axis=1)
    field = displacement_field(ref, disp, (50, 80))
    assert field.shape == (50, 80, 2)
    x, y = 33, 27  # inside the hull
    assert field[y, x, 0] == pytest.approx(0.5 + 0.01 * x - 0.02 * y, abs=1e-5)
    assert field[y, x, 1] == pytest.approx(-0.3 + 0.015 * y, abs=1e-5)
    corner = int(np.argmin(np.hypot(ref[:, 0] - 79, ref[:, 1] - 49)))  # outside: the nearest marker
    assert np.allclose(field[49, 79], disp[corner], atol=1e-5)
    with pytest.raises(InputError, match="at least 3"):
        displacement_field(ref[:2], disp[:2], (50, 80))


def test_the_motion_split_follows_a_known_shift_and_adds_up_to_the_frame() -> None:
    """A frame that is the reference shifted by (1.5, -0.75) px (cv2.warpAffine, independent of the
    probe's remap) is all marker motion: its markers part is the frame and its shading part the
    reference, away from the border; the two parts add up to the frame everywhere."""
    rng = np.random.default_rng(1)
    reference = cv2.GaussianBlur(rng.uniform(40, 220, (60, 80, 3)).astype(np.float32), (0, 0), 2.0)
    reference = np.clip(np.rint(reference), 0, 255).astype(np.uint8)
    shift = np.float32([[1, 0, 1.5], [0, 1, -0.75]])
    frame = cv2.warpAffine(reference, shift, (80, 60), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    field = np.zeros((60, 80, 2), dtype=np.float32)
    field[..., 0], field[..., 1] = 1.5, -0.75
    markers, shading = motion_parts(frame, reference, field)
    inner = (slice(4, -4), slice(4, -4))
    assert np.abs(markers[inner].astype(int) - frame[inner].astype(int)).max() <= 1
    assert np.abs(shading[inner].astype(int) - reference[inner].astype(int)).max() <= 2
    rebuilt = markers.astype(int) + shading.astype(int) - reference.astype(int)
    assert np.abs(rebuilt - frame.astype(int)).max() <= 1
    still, rest = motion_parts(frame, reference, np.zeros_like(field))
    assert np.array_equal(still, reference) and np.array_equal(rest, frame)
    with pytest.raises(InputError, match="size"):
        motion_parts(frame, reference[:-1], field)


def test_the_colour_transforms_keep_the_grey_level_and_mirror_the_signal() -> None:
    """grey: every channel of the signal is its luma (so the frame's luma is kept); mirrored: the
    signal flipped left to right over the same reference; a frame that is its reference stays it."""
    rng = np.random.default_rng(2)
    reference = rng.uniform(60, 180, (30, 40, 3))
    frame = np.clip(reference + rng.normal(0, 15, reference.shape), 0, 255).astype(np.uint8)
    grey, mirrored = colour_transforms(frame, reference)
    signal = frame - reference
    luma = signal @ np.array([0.299, 0.587, 0.114])
    for c in range(3):
        assert np.abs(grey[..., c] - (reference[..., c] + luma)).max() <= 0.5 + 1e-6
    assert np.abs(mirrored - (reference + signal[:, ::-1])).max() <= 0.5 + 1e-6
    ref_u8 = np.rint(reference).astype(np.uint8)
    same_grey, same_mirror = colour_transforms(ref_u8, ref_u8.astype(np.float64))
    assert np.array_equal(same_grey, ref_u8) and np.array_equal(same_mirror, ref_u8)
    with pytest.raises(InputError, match="size"):
        colour_transforms(frame, reference[:-1])


def test_the_probe_answers_per_material_on_an_authors_folder(tmp_path: Path) -> None:
    folder = write_authors_folder(tmp_path / "dev", n_trials=4)
    out = cue_probe(folder, shipped_checkpoint("letac-real-dev"), ProbeOptions(frames_per_material=5))
    assert set(out["materials"]) == {"gel", "soft_rubber"}
    for m in out["materials"].values():
        assert m["frames"] == 5
        for key in ("truth_travel_mm", "original_mm", "low_only_mm", "high_only_mm", "no_contact_mm"):
            assert np.isfinite(m[key])
        for key in ("original", "low_only", "high_only", "grey", "mirrored"):
            assert np.isfinite(m[f"{key}_mm"])
            corr = m[f"{key}_corr"]
            assert corr is None or -1.0 <= corr <= 1.0
        # these frames carry no marker grid, so there is no motion split to answer
        assert m["frames_tracked"] == 0
        assert m["markers_only_mm"] is None and m["shading_only_mm"] is None
    again = cue_probe(folder, shipped_checkpoint("letac-real-dev"), ProbeOptions(frames_per_material=5))
    assert again == out  # seeded


def test_the_motion_split_on_a_simulated_collection_tracks_every_frame(tmp_path: Path) -> None:
    """On frames with a marker grid (the shipped profile's) every probed frame is tracked and
    split, and a frame's markers-only part keeps no imprint: its answer is nearer the model's
    no-contact answer than the frame's own."""
    from letac.collect.config import CollectionConfig, ProtocolConfig
    from letac.collect.runner import collect_dataset

    config = CollectionConfig(
        objects=("rigid_block",),
        trials_per_object=2,
        sensor_profile="default",
        protocol=ProtocolConfig(empty_trial_fraction=0.5),
    )
    collect_dataset(config, tmp_path / "store", workers=1)
    out = cue_probe(
        tmp_path / "store", shipped_checkpoint("letac-real-dev"), ProbeOptions(frames_per_material=6)
    )
    m = out["materials"]["rigid_block"]
    assert m["frames_tracked"] == m["frames"] == 6
    assert np.isfinite(m["markers_only_mm"]) and np.isfinite(m["shading_only_mm"])
    assert abs(m["markers_only_mm"] - m["no_contact_mm"]) < abs(m["original_mm"] - m["no_contact_mm"])
