"""Checkpoints load with weights_only=True and refuse tampered/foreign files; export equals the eval model."""

from __future__ import annotations

import io
import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest_helpers import tiny_model_config

from letac.errors import CheckpointError
from letac.interfaces import Encoder
from letac.learning.checkpoint import load_checkpoint, save_checkpoint, write_manifest
from letac.learning.export import export_runtime, export_slim_checkpoint
from letac.learning.model import LeTacModel
from letac.learning.preprocessing import resize_image, uint8_batch_to_float
from letac.learning.runtime import load_runtime_model


def _trained_like_model(seed: int = 0) -> LeTacModel:
    torch.manual_seed(seed)
    model = LeTacModel(tiny_model_config())
    # Perturb BatchNorm statistics so eval mode differs from train mode (a stronger export check).
    with torch.no_grad():
        for module in model.modules():
            if isinstance(module, torch.nn.BatchNorm2d):
                module.running_mean.uniform_(-0.5, 0.5)
                module.running_var.uniform_(0.5, 2.0)
    return model.eval()


def _save(model: LeTacModel, path: Path) -> str:
    return save_checkpoint(path, model.config, model.state_dict(), {"seed": 0, "metrics": {"x": 1.0}})


def test_round_trip_with_weights_only(tmp_path: Path) -> None:
    model = _trained_like_model()
    path = tmp_path / "m.pt"
    sha = _save(model, path)
    raw = torch.load(path, weights_only=True)  # the plain safe loader accepts it
    assert raw["format"] == "letac-checkpoint" and isinstance(raw["model_config"], str)
    ckpt = load_checkpoint(path)
    assert ckpt.sha256 == sha and ckpt.model_config == model.config and ckpt.info["metrics"] == {"x": 1.0}
    clone = LeTacModel(ckpt.model_config)
    clone.load_state_dict(ckpt.state_dict)
    for k, v in model.state_dict().items():
        assert torch.equal(v, clone.state_dict()[k])


def test_tampered_weights_or_config_are_refused(tmp_path: Path) -> None:
    model = _trained_like_model()
    path = tmp_path / "m.pt"
    _save(model, path)
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["layer.a_f"][0] += 1e-3
    bad = tmp_path / "bad.pt"
    torch.save(payload, bad)
    with pytest.raises(CheckpointError, match="SHA-256"):
        load_checkpoint(bad)
    payload = torch.load(path, weights_only=True)
    payload["model_config"] = payload["model_config"].replace('"horizon": 15', '"horizon": 14')
    torch.save(payload, bad)
    with pytest.raises(CheckpointError, match="SHA-256"):
        load_checkpoint(bad)


def test_corrupt_bytes_and_manifest_mismatch_are_refused(tmp_path: Path) -> None:
    model = _trained_like_model()
    path = tmp_path / "m.pt"
    _save(model, path)
    write_manifest(path, {"command": "test"})
    load_checkpoint(path)  # manifest agrees
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="manifest"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError):
        load_checkpoint(path, verify_manifest=False)


class _Evil:
    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (print, ("this must never run",))


def test_foreign_files_are_refused(tmp_path: Path) -> None:
    plain = tmp_path / "plain.pt"
    torch.save({"state_dict": {"w": torch.zeros(2)}}, plain)
    with pytest.raises(CheckpointError, match="format tag"):
        load_checkpoint(plain)
    evil = tmp_path / "evil.pt"
    buffer = io.BytesIO()
    torch.save({"format": "letac-checkpoint", "x": _Evil()}, buffer, pickle_module=pickle)
    evil.write_bytes(buffer.getvalue())
    with pytest.raises(CheckpointError, match="not a letac checkpoint"):
        load_checkpoint(evil)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00not a checkpoint at all")
    with pytest.raises(CheckpointError):
        load_checkpoint(junk)
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")


def test_runtime_encoder_equals_eval_model(tmp_path: Path, rng: np.random.Generator) -> None:
    model = _trained_like_model(seed=3)
    path = tmp_path / "m.pt"
    _save(model, path)
    runtime = load_runtime_model(path)
    assert isinstance(runtime.encoder, Encoder)
    assert runtime.encoder.embedding_dim == 4
    frames = rng.integers(0, 256, (5, 40, 50, 3), dtype=np.uint8)
    resized = torch.from_numpy(np.stack([resize_image(f, model.config.preprocess) for f in frames]))
    with torch.no_grad():
        expected = model.embed(uint8_batch_to_float(resized)).to(torch.float64).numpy()
    got = np.stack([runtime.encoder.encode(f) for f in frames])
    assert got.dtype == np.float64 and got.shape == (5, 4)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(runtime.encoder.encode_batch(frames), expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(runtime.a_f, model.layer.a_f.detach().double().numpy())
    np.testing.assert_array_equal(runtime.l_f, np.tril(runtime.l_f))
    assert runtime.layer_config == model.config.layer

    exported = tmp_path / "runtime.pt"
    export_runtime(path, exported)
    from_file = load_runtime_model(exported)
    np.testing.assert_allclose(
        np.stack([from_file.encoder.encode(f) for f in frames]), expected, rtol=1e-5, atol=1e-5
    )
    np.testing.assert_array_equal(from_file.a_f, runtime.a_f)
    np.testing.assert_array_equal(from_file.l_f, runtime.l_f)


def test_edited_runtime_file_and_slim_export(tmp_path: Path) -> None:
    model = _trained_like_model()
    path = tmp_path / "m.pt"
    _save(model, path)
    exported = tmp_path / "runtime.pt"
    export_runtime(path, exported)
    module = torch.jit.load(str(exported), _extra_files=(extra := {"letac_runtime.json": ""}))
    meta = json.loads(extra["letac_runtime.json"])
    meta["a_f"][0] += 1.0
    edited = tmp_path / "edited.pt"
    torch.jit.save(module, str(edited), _extra_files={"letac_runtime.json": json.dumps(meta)})
    with pytest.raises(CheckpointError, match="SHA-256"):
        load_runtime_model(edited)
    slim = tmp_path / "slim.pt"
    export_slim_checkpoint(path, slim)
    assert load_checkpoint(slim).training_state is None


def test_benchmark_encoder_reports_both_variants(tmp_path: Path) -> None:
    from letac.bench.encoder import benchmark_encoder

    model = _trained_like_model()
    path = tmp_path / "m.pt"
    _save(model, path)
    threads = torch.get_num_threads()
    try:
        result = benchmark_encoder(path, repeats=10, frame_shape=(30, 40))
    finally:
        torch.set_num_threads(threads)
    assert result["runtime_encode"]["median_ms"] > 0 and result["eager_encode"]["median_ms"] > 0
    assert result["max_abs_diff"] < 1e-5
    assert result["input_px"] == [24, 24]


def _bad_model_files(tmp_path: Path, rng: np.random.Generator) -> list[tuple[str, Path]]:
    """Files a user may pass as --checkpoint by mistake, each with the reason the message gives."""
    import cv2

    good = tmp_path / "good.pt"
    _save(_trained_like_model(seed=1), good)
    exported = tmp_path / "exported.pt"
    export_runtime(good, exported)
    cut = "a truncated or damaged zip archive"
    files = [
        ("not a torch file (unrecognised bytes)", rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()),
        ("a PNG image", cv2.imencode(".png", np.zeros((8, 8, 3), np.uint8))[1].tobytes()),
        (cut, good.read_bytes()[: good.stat().st_size // 2]),
        (cut, good.read_bytes()[:-30]),  # only the end cut off
        (cut, exported.read_bytes()[: exported.stat().st_size // 2]),
        ("an empty file", b""),
    ]
    out = []
    for k, (why, data) in enumerate(files):
        path = tmp_path / f"bad{k}.pt"
        path.write_bytes(data)
        out.append((why, path))
    return out


def test_files_that_are_not_checkpoints_get_one_plain_message(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    for why, path in _bad_model_files(tmp_path, rng):
        for loader in (load_checkpoint, load_runtime_model):
            with pytest.raises(CheckpointError) as info:
                loader(path)
            msg = str(info.value)
            assert msg.startswith(f"not a letac checkpoint ({path}): {why}"), msg
            assert "\n" not in msg
            for torch_words in ("weights_only", "Weights only", "miniz", "Errno", "PytorchStreamReader"):
                assert torch_words not in msg, msg


def test_cli_says_not_a_letac_checkpoint(tmp_path: Path, rng: np.random.Generator) -> None:
    import subprocess
    import sys

    png = next(path for why, path in _bad_model_files(tmp_path, rng) if why == "a PNG image")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "letac.cli.main",
            "export",
            "--checkpoint",
            str(png),
            "--out",
            str(tmp_path / "x.pt"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        f"letac: error: not a letac checkpoint ({png}): a PNG image; "
        "use a file written by `letac train` or `letac export`"
    ]
