"""Helpers for the learning tests: a tiny synthetic grasp data set and a tiny model config.

The synthetic data set follows the GraspDataset protocol: every trial has a slip width p_slip and
frames taken at widths p < p_slip; each image shows a bright disc whose radius grows with
p_slip - p (so an image-only model can learn the remaining travel), plus seeded noise.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from letac.control.mpc_problem import LayerMPCConfig
from letac.datasets.records import FrameRecord
from letac.learning.encoders import EncoderConfig
from letac.learning.model import ModelConfig
from letac.learning.preprocessing import PreprocessConfig
from letac.learning.training import TrainConfig


@dataclass
class SyntheticDataset:
    """In-memory GraspDataset stand-in (images drawn on demand from the seed)."""

    records: Sequence[FrameRecord]
    image_shape: tuple[int, int]
    seed: int

    def image(self, index: int) -> NDArray[np.uint8]:
        r = self.records[index]
        h, w = self.image_shape
        yy, xx = np.mgrid[0:h, 0:w]
        travel = r.p_slip_mm - r.width_mm
        radius = 2.0 + 3.0 * travel
        disc = ((yy - h / 2) ** 2 + (xx - w / 2) ** 2) < radius**2
        noise = np.random.default_rng([self.seed, index]).normal(0.0, 6.0, (h, w, 3))
        base = np.full((h, w, 3), 60.0)
        tint = np.array([200.0, 120.0, 90.0]) if r.material == "a" else np.array([90.0, 200.0, 120.0])
        img = base + disc[..., None] * tint + noise
        return np.clip(img, 0, 255).astype(np.uint8)

    def trial_ids(self) -> list[str]:
        return sorted({r.trial_id for r in self.records})

    def fingerprint(self) -> str:
        return hashlib.sha256(f"synthetic/{len(self.records)}/{self.seed}".encode()).hexdigest()


def make_synthetic_dataset(n_trials: int = 12, frames_per_trial: int = 8, seed: int = 0) -> SyntheticDataset:
    """A small seeded synthetic data set (materials "a" and "b")."""
    rng = np.random.default_rng(seed)
    records = []
    for t in range(n_trials):
        material = "a" if t % 2 == 0 else "b"
        p_slip = float(rng.uniform(15.0, 20.0))
        for k in range(frames_per_trial):
            travel = float(rng.uniform(0.3, 3.0))
            records.append(
                FrameRecord(
                    trial_id=f"{material}/tr_{t}",
                    material=material,
                    frame_index=k,
                    width_mm=p_slip - travel,
                    velocity_mm_s=float(rng.uniform(-1.0, 1.0)),
                    p_slip_mm=p_slip,
                    load_n=float("nan"),
                    load_r_mm=float("nan"),
                    in_contact=True,
                    label_kind="measured",
                    object_name=f"obj_{material}",
                )
            )
    return SyntheticDataset(records=records, image_shape=(32, 32), seed=seed)


def split_half(dataset: SyntheticDataset) -> tuple[list[int], list[int]]:
    """Trial-level split: the last quarter of the trials validates."""
    trials = dataset.trial_ids()
    val_trials = set(trials[: max(1, len(trials) // 4)])
    train = [i for i, r in enumerate(dataset.records) if r.trial_id not in val_trials]
    val = [i for i, r in enumerate(dataset.records) if r.trial_id in val_trials]
    return train, val


def tiny_model_config() -> ModelConfig:
    """A model small enough to train in a second: 24x24 input, two conv stages, M = 4."""
    return ModelConfig(
        encoder=EncoderConfig(embedding_dim=4, channels=(8, 16), pool_px=2, hidden=(16,)),
        preprocess=PreprocessConfig(height_px=24, width_px=24),
        layer=LayerMPCConfig(embedding_dim=4),
    )


def tiny_train_config(**overrides: object) -> TrainConfig:
    """Training settings for the tiny model (a few epochs, no early stopping)."""
    kwargs: dict[str, object] = {
        "model": tiny_model_config(),
        "epochs": 3,
        "batch_size": 16,
        "lr": 3e-3,
        "warmup_epochs": 0.0,
        "patience_epochs": 0,
        "num_threads": 1,
    }
    kwargs.update(overrides)
    return TrainConfig(**kwargs)  # type: ignore[arg-type]


def write_authors_folder(root: Path, n_trials: int = 6, frames_per_stage: int = 3, seed: int = 0) -> Path:
    """A tiny folder in the authors' layout (two objects, labels in <object>.npy, an empty folder).

    Images are 48x48 JPEGs with a disc whose radius grows with p_slip - p, as in the in-memory set.
    """
    import cv2

    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    for obj, objname in (("gel", "gel"), ("soft_rubber_1", "soft_black")):
        labels: dict[str, float] = {}
        for t in range(1, n_trials + 1):
            p_slip = float(rng.uniform(8.0, 11.0))
            labels[str(t)] = p_slip
            x_mm, y_mm = float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5))
            k = 1
            for stage in (1, 2):
                width = p_slip - float(rng.uniform(0.5, 2.5))
                trial_dir = root / obj / f"tr_{t}_dp_{stage}_{objname}_x_{x_mm}_y_{y_mm}_gp_{width}"
                trial_dir.mkdir(parents=True)
                for _ in range(frames_per_stage):
                    yy, xx = np.mgrid[0:48, 0:48]
                    disc = ((yy - 24) ** 2 + (xx - 24) ** 2) < (3.0 + 4.0 * (p_slip - width)) ** 2
                    img = np.clip(50 + 150 * disc[..., None] + rng.normal(0, 5, (48, 48, 3)), 0, 255)
                    cv2.imwrite(str(trial_dir / f"gp_{width}_frame{k:06d}.jpg"), img.astype(np.uint8))
                    k += 1
        np.save(root / f"{obj}.npy", labels, allow_pickle=True)  # type: ignore[arg-type]
    for t in range(1, 3):
        trial_dir = root / "empty" / f"tr_{t}_dp_1_empty_x_0_y_0_gp_30.0"
        trial_dir.mkdir(parents=True)
        for k in range(1, frames_per_stage + 1):
            img = np.clip(50 + rng.normal(0, 5, (48, 48, 3)), 0, 255).astype(np.uint8)
            cv2.imwrite(str(trial_dir / f"gp_30.0_frame{k:06d}.jpg"), img)
    return root
