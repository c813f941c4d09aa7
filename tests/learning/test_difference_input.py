"""The difference input (``PreprocessConfig.input = "difference"``): the frame minus its sensor's
no-contact reference, the same tensor in training, offline evaluation, the exported encoder and
the closed loop; the reference from each data format (and a clear error where there is none)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest_helpers import make_synthetic_dataset, split_half, tiny_model_config, tiny_train_config
from numpy.typing import NDArray

from letac.datasets import open_dataset
from letac.datasets.store import DatasetWriter, TrialData, ZarrGraspDataset
from letac.errors import ConfigError, DataError, InputError
from letac.learning.checkpoint import load_checkpoint, save_checkpoint
from letac.learning.data import build_frame_tensors
from letac.learning.export import export_runtime
from letac.learning.model import LeTacModel, ModelConfig
from letac.learning.preprocessing import (
    AugmentConfig,
    Normalise,
    PreprocessConfig,
    augment_batch,
    model_input,
    uint8_batch_to_float,
)
from letac.learning.runtime import load_runtime_model
from letac.learning.training import train


def _difference_config() -> ModelConfig:
    base = tiny_model_config()
    return dataclasses.replace(base, preprocess=dataclasses.replace(base.preprocess, input="difference"))


class _ReferencedDataset:
    """The synthetic set with a different no-contact frame per trial (a tinted background)."""

    def __init__(self) -> None:
        self._base = make_synthetic_dataset(n_trials=8, frames_per_trial=4, seed=3)
        self.records = self._base.records
        self.image_shape = self._base.image_shape

    def _tint(self, trial_id: str) -> NDArray[np.int16]:
        k = self.trial_ids().index(trial_id)
        return np.array([10 * (k % 3), -8 * (k % 2), 5], dtype=np.int16)

    def image(self, index: int) -> NDArray[np.uint8]:
        tint = self._tint(self.records[index].trial_id)
        return np.clip(self._base.image(index).astype(np.int16) + tint, 0, 255).astype(np.uint8)

    def reference_image(self, trial_id: str) -> NDArray[np.uint8]:
        h, w = self.image_shape
        return np.clip(np.full((h, w, 3), 60, dtype=np.int16) + self._tint(trial_id), 0, 255).astype(np.uint8)

    def trial_ids(self) -> list[str]:
        return self._base.trial_ids()

    def fingerprint(self) -> str:
        return "referenced-" + self._base.fingerprint()


def test_difference_is_the_signed_change_offset_by_128() -> None:
    pre = PreprocessConfig(height_px=8, width_px=8, input="difference")
    rng = np.random.default_rng(0)
    ref = rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)
    frame = rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)
    out = model_input(frame, pre, ref)
    expected = [
        min(255, max(0, int(a) - int(b) + 128)) for a, b in zip(frame.ravel(), ref.ravel(), strict=True)
    ]
    assert out.dtype == np.uint8 and out.ravel().tolist() == expected
    assert (model_input(ref, pre, ref) == 128).all()  # no contact: no change
    with pytest.raises(InputError, match="no-contact frame"):
        model_input(frame, pre)
    frame_pre = PreprocessConfig(height_px=8, width_px=8)
    assert np.array_equal(model_input(frame, frame_pre, ref), frame)  # a frame model ignores it
    # Normalise takes the offset off: "no change" is (0 - mean) / std.
    norm = Normalise(dataclasses.replace(pre, mean=(0.1, 0.0, 0.0), std=(0.5, 0.2, 0.2)))
    value = norm(torch.full((1, 3, 2, 2), 128.0))
    assert torch.allclose(value[0, :, 0, 0], torch.tensor([-0.2, 0.0, 0.0]), atol=1e-6)


def test_augmentation_acts_on_the_difference_not_the_offset() -> None:
    cfg = AugmentConfig(
        enabled=True, blur_prob=0.0, noise_std=0.0, shift_max_px=0, lowpass_swap=0.5, hue_rotation_deg=30.0
    )
    unchanged = torch.full((4, 3, 16, 16), 128.0)
    out = augment_batch(unchanged, cfg, torch.Generator().manual_seed(0), offset_dn=128.0)
    assert torch.allclose(out, unchanged, atol=1e-4)  # a gain of zero change is zero change
    frame_like = augment_batch(unchanged, cfg, torch.Generator().manual_seed(0))
    assert not torch.allclose(frame_like, unchanged, atol=1.0)  # as a frame, its level moves
    noisy = dataclasses.replace(cfg, noise_std=2.0, shift_max_px=2, blur_prob=0.5)
    a = augment_batch(unchanged, noisy, torch.Generator().manual_seed(5), offset_dn=128.0)
    b = augment_batch(unchanged, noisy, torch.Generator().manual_seed(5), offset_dn=128.0)
    assert torch.equal(a, b)


def test_training_cache_subtracts_each_trials_reference() -> None:
    ds = _ReferencedDataset()
    pre = _difference_config().preprocess
    idx = list(range(0, len(ds.records), 3))
    frames = build_frame_tensors(ds, idx, pre)
    for row, i in enumerate(idx):
        ref = ds.reference_image(ds.records[i].trial_id)
        assert np.array_equal(frames.images[row].numpy(), model_input(ds.image(i), pre, ref))
    # The per-trial tint cancels: the same frame under two tints gives one input.
    tinted = model_input(ds.image(0), pre, ds.reference_image(ds.records[0].trial_id))
    untinted = model_input(ds._base.image(0), pre, np.full((32, 32, 3), 60, dtype=np.uint8))
    assert np.abs(tinted.astype(int) - untinted.astype(int)).max() <= 1


def test_first_frame_reference_is_the_trials_first_frame() -> None:
    ds = _ReferencedDataset()
    pre = dataclasses.replace(_difference_config().preprocess, reference="first_frame")
    idx = [5, 6, 7, 12]
    frames = build_frame_tensors(ds, idx, pre)
    for row, i in enumerate(idx):
        first = next(
            j for j, r in enumerate(ds.records) if r.trial_id == ds.records[i].trial_id and r.frame_index == 0
        )
        assert np.array_equal(frames.images[row].numpy(), model_input(ds.image(i), pre, ds.image(first)))
    assert (build_frame_tensors(ds, [4], pre).images == 128).all()  # frame 0 of its trial: no change
    with pytest.raises(ConfigError, match=r"preprocess\.reference"):
        PreprocessConfig(reference="median")  # type: ignore[arg-type]


def test_exported_encoder_repeats_training_input_and_needs_the_reference(tmp_path: Path) -> None:
    torch.manual_seed(0)
    config = _difference_config()
    model = LeTacModel(config).eval()
    ckpt = tmp_path / "diff.pt"
    save_checkpoint(ckpt, config, model.state_dict(), {"note": "difference"})
    loaded = load_checkpoint(ckpt)
    assert loaded.model_config.preprocess.input == "difference"
    assert loaded.model_config == config
    # A checkpoint written before the option reads as a frame model.
    old = ModelConfig.from_json(tiny_model_config().to_json().replace('"input": "frame", ', ""))
    assert old.preprocess.input == "frame"
    ds = _ReferencedDataset()
    idx = [1, 9, 17]
    training = build_frame_tensors(ds, idx, config.preprocess)
    with torch.no_grad():
        expected = loaded.eval_model().embed(uint8_batch_to_float(training.images)).to(torch.float64)
    export_runtime(ckpt, tmp_path / "diff.runtime")
    for source in (ckpt, tmp_path / "diff.runtime"):
        runtime = load_runtime_model(source)
        with pytest.raises(InputError, match="set_reference"):
            runtime.encoder.encode(ds.image(idx[0]))
        for row, i in enumerate(idx):
            runtime.encoder.set_reference(ds.reference_image(ds.records[i].trial_id))
            same_input = runtime.encoder.network_input(ds.image(i))
            assert np.array_equal(same_input, training.images[row].numpy())  # the same tensor, bit for bit
            f = runtime.encoder.encode(ds.image(i))
            assert np.allclose(f, expected[row].numpy(), atol=1e-5), source


def test_store_keeps_the_reference_and_says_when_it_has_none(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, (3, 6, 8, 3), dtype=np.uint8)
    reference = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)

    def trial(tid: str, ref: NDArray[np.uint8] | None) -> TrialData:
        n = frames.shape[0]
        return TrialData(
            trial_id=tid,
            material="gel_block",
            object_name="gel_block",
            label_kind="measured",
            frames=frames,
            width_mm=np.full(n, 20.0),
            velocity_mm_s=np.zeros(n),
            label_mm=np.full(n, 21.0),
            load_n=np.ones(n),
            in_contact=np.ones(n, dtype=bool),
            time_s=np.arange(n) / 60.0,
            p_slip_mm=21.0,
            reference=ref,
        )

    with pytest.raises(InputError, match="reference must be one uint8 frame"):
        trial("bad", reference[:3])
    writer = DatasetWriter(tmp_path / "ds", {"source": "test"})
    with_ref, without = trial("with-ref", reference), trial("no-ref", None)
    writer.write(with_ref)
    writer.write(without)
    writer.finish()
    ds = open_dataset(tmp_path / "ds")
    assert isinstance(ds, ZarrGraspDataset)
    assert np.array_equal(ds.reference_image("with-ref"), reference)
    back = ds.trial_data("with-ref")
    assert back.reference is not None and back.digest() == with_ref.digest() == ds.trial_digests()["with-ref"]
    assert ds.trial_data("no-ref").digest() == ds.trial_digests()["no-ref"]
    with pytest.raises(DataError, match=r"no no-contact reference frame.*letac collect"):
        ds.reference_image("no-ref")
    no_ref_rows = [i for i, r in enumerate(ds.records) if r.trial_id == "no-ref"]
    with pytest.raises(DataError, match="no no-contact reference frame"):
        build_frame_tensors(ds, no_ref_rows, _difference_config().preprocess)
    build_frame_tensors(ds, no_ref_rows, tiny_model_config().preprocess)  # a frame model needs none


def test_collector_records_each_trials_sensor_reference(tmp_path: Path) -> None:
    from letac.collect.config import CollectionConfig
    from letac.collect.runner import collect_dataset, trial_sensor

    config = CollectionConfig(
        objects=("rigid_block",),
        trials_per_object=2,
        frame_height_px=48,
        frame_width_px=64,
        store_truth=False,
    )
    config = dataclasses.replace(config, sensor=dataclasses.replace(config.sensor, variants=3))
    collect_dataset(config, tmp_path / "ds", workers=1)
    ds = open_dataset(tmp_path / "ds")
    assert isinstance(ds, ZarrGraspDataset)
    for tid in ds.stored_trial_ids():
        variant = int(ds.trial_attrs(tid)["extra"]["sensor_variant"])
        expected = trial_sensor(config, variant, 0).reference_frame().image
        assert np.array_equal(ds.reference_image(tid), expected), tid


def test_profiled_collection_records_each_trials_recording(tmp_path: Path) -> None:
    from letac.collect.config import CollectionConfig
    from letac.collect.runner import collect_dataset, trial_sensor

    config = CollectionConfig(
        objects=("gel_block",), trials_per_object=2, store_truth=False, sensor_profile="default"
    )
    collect_dataset(config, tmp_path / "ds", workers=1)
    ds = open_dataset(tmp_path / "ds")
    assert isinstance(ds, ZarrGraspDataset)
    seen = []
    for tid in ds.stored_trial_ids():
        extra = ds.trial_attrs(tid)["extra"]
        sensor = trial_sensor(config, int(extra["sensor_variant"]), int(extra["sensor_recording"]))
        expected = sensor.reference_frame().image
        assert np.array_equal(ds.reference_image(tid), expected), tid
        seen.append(expected)
    assert not all(np.array_equal(seen[0], other) for other in seen[1:])  # one per recording


def test_authors_reference_is_the_median_of_the_empty_frames(tmp_path: Path) -> None:
    import shutil

    import cv2
    from conftest_helpers import write_authors_folder

    root = write_authors_folder(tmp_path / "authors", n_trials=2)
    jpegs = sorted((root / "empty").glob("*/*.jpg"))
    jpegs[0].unlink()  # five no-contact frames: an odd count, all used
    written = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in jpegs[1:]]
    assert len(written) == 5
    ds = open_dataset(root)
    ref = ds.reference_image(ds.trial_ids()[0])
    assert np.array_equal(ref, np.median(np.stack(written), axis=0).astype(np.uint8))
    assert ref is ds.reference_image(ds.trial_ids()[-1])  # one sensor, one reference
    shutil.rmtree(root / "empty")
    with pytest.raises(DataError, match="no 'empty' folder of no-contact frames"):
        open_dataset(root).reference_image("gel/tr_1")


def test_difference_model_trains_and_evaluates_reproducibly(tmp_path: Path) -> None:
    ds = _ReferencedDataset()
    config = tiny_train_config(model=_difference_config(), epochs=2)
    split = split_half(ds)  # type: ignore[arg-type]
    a = train(ds, tmp_path / "a", config, split=split, progress=False)  # type: ignore[arg-type]
    b = train(ds, tmp_path / "b", config, split=split, progress=False)  # type: ignore[arg-type]
    wa, wb = load_checkpoint(a.best_path).state_dict, load_checkpoint(b.best_path).state_dict
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert np.isfinite(a.best_metrics["val"]["mae_terminal_mm"])


def test_loop_gives_the_controller_the_episode_reference() -> None:
    from letac.interfaces import ReferenceController
    from letac.runtime.loop import run_episode
    from letac.runtime.safety import SafetyLimits
    from letac.runtime.sim_run import load_objects
    from letac.sim.world import GraspWorld, SimClock

    seen: list[NDArray[np.uint8]] = []

    class Holder:
        name, rate_hz, uses_tactile, fallback_count = "hold", 25.0, True, 0

        def diagnostics(self) -> dict[str, float]:
            return {}

        def reset(self, gripper: object, seed: int | None = None) -> None:
            pass

        def set_reference(self, image: NDArray[np.uint8]) -> None:
            seen.append(image.copy())

        def step(self, observation: object) -> object:
            from letac.types import WidthCommand

            return WidthCommand(width_mm=40.0, speed_mm_s=0.0)

    assert isinstance(Holder(), ReferenceController)
    objects = load_objects()
    world = GraspWorld(objects[sorted(objects)[0]], None, seed=0)
    reference = world.sensor.reference_frame().image
    common = {"features": None, "duration_s": 0.08, "safety": SafetyLimits()}
    run_episode(Holder(), world.gripper, world.sensor, SimClock(world), reference_image=reference, **common)  # type: ignore[arg-type]
    assert len(seen) == 1 and np.array_equal(seen[0], reference)
    run_episode(Holder(), world.gripper, world.sensor, SimClock(world), **common)  # type: ignore[arg-type]
    assert len(seen) == 2 and seen[1].shape == reference.shape  # the first frame the sensor gave
