"""The authors' reader on the real development folder: counts, labelling rules, split by trial."""

from __future__ import annotations

import math
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from letac.datasets import AuthorsDataset, AuthorsLabelOptions, open_dataset, split_by_trial

# Trials per object folder in ../shared/data/letac-real-dev (trial id mod 5 in {0, 1}).
TRIALS_PER_OBJECT = {
    "3D_printing_1": 79,
    "3D_printing_2": 33,
    "3D_printing_3": 77,
    "empty": 147,
    "gel": 103,
    "hard_rubber": 71,
    "soft_rubber_1": 95,
    "soft_rubber_2": 73,
}


_CACHE: dict[str, AuthorsDataset] = {}


@pytest.fixture
def real_root(real_dev_dir: Path) -> Path:
    return Path(real_dev_dir)


@pytest.fixture
def real(real_root: Path) -> AuthorsDataset:
    """Opened once per test module (indexing takes ~0.4 s)."""
    if "ds" not in _CACHE:
        ds = open_dataset(real_root, seed=7)
        assert isinstance(ds, AuthorsDataset)
        _CACHE["ds"] = ds
    return _CACHE["ds"]


def test_counts_match_readme(real: AuthorsDataset, real_root: Path) -> None:
    # Independent count with pathlib globbing.
    jpgs = list(real_root.glob("*/tr_*/*.jpg"))
    assert len(jpgs) == 13_160  # the README's figure
    found = Counter()
    for obj_dir in real_root.iterdir():
        if obj_dir.is_dir():
            found[obj_dir.name] = len({re.match(r"tr_(\d+)_", d.name).group(1) for d in obj_dir.iterdir()})
    assert dict(found) == TRIALS_PER_OBJECT
    # Every indexed frame is kept or belongs to a dropped trial; frames match the folders.
    kept = Counter(r.object_name for r in real.records)
    dropped_frames = sum(
        len(list(real_root.glob(f"{tid.split('/')[0]}/{tid.split('/')[1]}_dp_*/*.jpg")))
        for tid in real.dropped
    )
    assert sum(kept.values()) + dropped_frames == 13_160
    ids = {r.trial_id for r in real.records} | set(real.dropped)
    per_object = Counter(t.split("/")[0] for t in ids)
    assert dict(per_object) == TRIALS_PER_OBJECT
    assert all(int(t.split("tr_")[1]) % 5 in (0, 1) for t in ids)
    assert real.image_shape == (224, 224)


def test_cutoffs_drop_exactly_the_high_labels(real: AuthorsDataset, real_root: Path) -> None:
    for obj in TRIALS_PER_OBJECT:
        if obj == "empty":
            continue
        labels = np.load(real_root / f"{obj}.npy", allow_pickle=True)[()]
        cut = 11.5 if obj in ("gel", "hard_rubber") else 25.0
        high = {f"{obj}/tr_{k}" for k, v in labels.items() if v >= cut}
        assert {t for t in real.dropped if t.startswith(obj + "/")} == high
        measured = {
            r.trial_id: r.p_slip_mm
            for r in real.records
            if r.object_name == obj and r.label_kind == "measured"
        }
        assert measured == {f"{obj}/tr_{k}": float(v) for k, v in labels.items() if v < cut}


def test_pseudo_labels_follow_per_object_fit_on_r(real: AuthorsDataset) -> None:
    for obj in TRIALS_PER_OBJECT:
        if obj == "empty":
            continue
        recs = [r for r in real.records if r.object_name == obj]
        meas = [r for r in recs if r.label_kind == "measured"]
        # Independent reference: numpy polyfit over frames (the authors fit per frame).
        slope, intercept = np.polyfit([r.load_r_mm for r in meas], [r.p_slip_mm for r in meas], 1)
        for r in recs:
            if r.label_kind == "pseudo":
                assert r.p_slip_mm == pytest.approx(intercept + slope * r.load_r_mm, abs=1e-9)
        assert slope < 0  # Coulomb: more load, tighter grip needed


def test_empty_and_contact_frame_rules(real: AuthorsDataset, real_root: Path) -> None:
    empty = [r for r in real.records if r.label_kind == "empty"]
    assert len(empty) == 1470
    for r in empty:
        assert not r.in_contact and r.width_mm == 30.0 and r.material == "empty"
        assert 28.0 <= r.p_slip_mm <= 29.0
        assert r.velocity_mm_s == pytest.approx((r.p_slip_mm - 30.0) / 3.0)
    contact = [r for r in real.records if r.label_kind != "empty"]
    v = np.array([r.velocity_mm_s for r in contact])
    assert (
        np.all(np.abs(v) < 1.0)
        and abs(v.mean()) < 0.05
        and v.std() == pytest.approx(1 / math.sqrt(3), rel=0.05)
    )
    # Widths come from the frame file names.
    for i in range(0, len(real.records), 997):
        rec = real.records[i]
        if rec.in_contact:
            name = real.image_path(i).name
            assert rec.width_mm == float(re.match(r"gp_(.+)_frame", name).group(1))


def test_images_are_rgb(real: AuthorsDataset) -> None:
    import imageio.v3 as iio

    for i in (0, 5000, len(real.records) - 1):
        ours = real.image(i)
        ref = iio.imread(real.image_path(i))  # imageio decodes to RGB
        assert ours.shape == ref.shape == (224, 224, 3) and ours.dtype == np.uint8
        assert np.abs(ours.astype(int) - ref.astype(int)).mean() < 2.0
        assert np.abs(ours.astype(int) - ref[..., ::-1].astype(int)).mean() > 5.0


def test_seeded_draws(real: AuthorsDataset, real_root: Path) -> None:
    again = AuthorsDataset(real_root, seed=7)
    other = AuthorsDataset(real_root, seed=8)
    assert [repr(r) for r in again.records] == [repr(r) for r in real.records]  # nan != nan
    assert again.fingerprint() == real.fingerprint() != other.fingerprint()
    assert [r.velocity_mm_s for r in other.records] != [r.velocity_mm_s for r in real.records]
    no_pseudo = AuthorsDataset(
        real_root, AuthorsLabelOptions(pseudo_labels=False, include_empty=False), seed=7
    )
    assert {r.label_kind for r in no_pseudo.records} == {"measured"}
    assert no_pseudo.fingerprint() != real.fingerprint()


def test_split_by_trial_never_leaks(real: AuthorsDataset) -> None:
    train, val = split_by_trial(real, 0.2, seed=3)
    assert sorted(train + val) == list(range(len(real.records)))
    t_ids = {real.records[i].trial_id for i in train}
    v_ids = {real.records[i].trial_id for i in val}
    assert not (t_ids & v_ids)
    assert len(v_ids) / (len(v_ids) + len(t_ids)) == pytest.approx(0.2, abs=0.02)
    assert {real.records[i].material for i in val} == {r.material for r in real.records}
    assert split_by_trial(real, 0.2, seed=3) == (train, val)
    assert split_by_trial(real, 0.2, seed=4) != (train, val)
