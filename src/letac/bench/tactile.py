"""Latency and accuracy of tactile perception, for ``letac bench tactile`` (one JSON object).

Latency: :class:`~letac.tactile.features.TactileFeatureStream` on simulated 240 x 320 frames of
grasps tightening under load (each of the renderer's benchmark contacts ramped over
``frames_per_contact`` frames, as a stream would see them), timed per update with
``time.perf_counter`` (wall) and ``time.thread_time`` (CPU of this thread, which reads less
high on a loaded machine). Each of ``repeats`` rounds gives a p50 and p99; the report gives the
medians over rounds. Side by side in the same process: the depth-based contact area (Poisson
solve per frame) and a naive baseline (markers detected from scratch and the difference image
inpainted, per frame), so ratios do not depend on the machine's load of the moment.
Accuracy: marker error against the simulator's ground truth, contact IoU and depth RMSE on a few
presses (the figures the tests assert), so a report carries them too. Units: ms, px, mm.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.tactile.contact import (
    ContactConfig,
    contact_mask_from_depth,
    contact_mask_from_difference,
    difference_image,
)
from letac.tactile.depth import (
    DepthCalibration,
    DepthReconstructor,
    ball_press_patch,
    simulated_calibration,
)
from letac.tactile.features import FeatureConfig, TactileFeatureStream
from letac.tactile.markers import MarkerTracker, detect_markers
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec

__all__ = ["benchmark_tactile", "press_ramp"]


def press_ramp(patch: ContactPatch, n: int) -> list[ContactPatch]:
    """A press that deepens and shears linearly over ``n`` frames (a grasp tightening under load)."""
    out = []
    for k in range(1, n + 1):
        s = k / n
        out.append(
            ContactPatch(
                surface=patch.surface,
                gel_depth_mm=patch.gel_depth_mm * s,
                squeeze_mm=patch.squeeze_mm * s,
                conformity=patch.conformity,
                center_mm=patch.center_mm,
                shear_mm=(patch.shear_mm[0] * s, patch.shear_mm[1] * s),
                stick_ratio=patch.stick_ratio,
                slip_mm=patch.slip_mm,
            )
        )
    return out


def _time_rounds(
    run_one: Callable[[NDArray[np.uint8]], object],
    reset: Callable[[], None],
    frames: list[NDArray[np.uint8]],
    repeats: int,
) -> dict[str, float]:
    p50, p99, c50, c99 = [], [], [], []
    for _ in range(repeats):
        reset()
        wall: list[float] = []
        cpu: list[float] = []
        for f in frames:
            t0 = time.perf_counter()
            c0 = time.thread_time()
            run_one(f)
            cpu.append((time.thread_time() - c0) * 1e3)
            wall.append((time.perf_counter() - t0) * 1e3)
        p50.append(float(np.percentile(wall, 50)))
        p99.append(float(np.percentile(wall, 99)))
        c50.append(float(np.percentile(cpu, 50)))
        c99.append(float(np.percentile(cpu, 99)))
    return {
        "p50": statistics.median(p50),
        "p99": statistics.median(p99),
        "cpu_p50": statistics.median(c50),
        "cpu_p99": statistics.median(c99),
    }


def _iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else 1.0


def _accuracy(renderer: Any, calibration: DepthCalibration, patches: list[ContactPatch]) -> dict[str, float]:
    """Marker error/recall over ramps of the benchmark contacts; IoU and depth RMSE on presses."""
    ref = renderer.reference_frame()
    errors: list[NDArray[np.float64]] = []
    recalls: list[float] = []
    seq = 1
    for patch in patches:
        if patch.stick_ratio <= 0.05:
            continue  # gross slip: markers lose their identity by design
        tracker = MarkerTracker()
        tracker.reset(ref.image)
        d = np.hypot(
            *(tracker.reference_px[:, None, :] - ref.truth.marker_ref_px[None, :, :]).transpose(2, 0, 1)
        )
        j = d.argmin(axis=1)
        for p in press_ramp(patch, 5):
            frame = renderer.render(p, seq=seq)
            seq += 1
            res = tracker.track(frame.image)
            err = np.hypot(*(res.positions_px - frame.truth.marker_px[j]).T)
            vis = frame.truth.marker_visible[j]
            errors.append(err[res.valid & vis])
            recalls.append(float(np.mean(res.valid[vis] & (err[vis] < 1.0))))
    all_err = np.concatenate(errors)
    recon = DepthReconstructor(calibration, ref.image)
    ious_depth, ious_diff, rmse_frac = [], [], []
    presses = [
        ball_press_patch(6.0, 0.5, (1.0, 0.5)),
        ball_press_patch(10.0, 0.4, (-1.0, 0.0)),
        ball_press_patch(3.0, 0.35, (-1.0, 0.5)),
        ContactPatch(
            surface=SurfaceSpec(kind=SurfaceKind.CYLINDER, radius_mm=5.0, size_mm=(8.0, 8.0), axis_deg=30.0),
            gel_depth_mm=0.5,
            squeeze_mm=0.5,
            conformity=0.0,
        ),
        ContactPatch(
            surface=SurfaceSpec(kind=SurfaceKind.BOX, size_mm=(7.0, 5.0), fillet_mm=1.0, axis_deg=20.0),
            gel_depth_mm=0.45,
            squeeze_mm=0.45,
            conformity=0.0,
        ),
    ]
    cfg = ContactConfig()
    for i, p in enumerate(presses):
        frame = renderer.render(p, seq=100 + i)
        depth = recon.depth_mm(frame.image)
        truth = frame.truth
        ious_depth.append(_iou(contact_mask_from_depth(depth, cfg), truth.contact_mask))
        ious_diff.append(
            _iou(
                contact_mask_from_difference(difference_image(frame.image, ref.image, cfg), cfg),
                truth.contact_mask,
            )
        )
        if p.surface.kind is SurfaceKind.SPHERE:
            err = depth - truth.depth_mm
            rmse_frac.append(
                float(np.sqrt(np.mean(err[truth.contact_mask] ** 2))) / float(truth.depth_mm.max())
            )
    return {
        "marker_err_median_px": float(np.median(all_err)),
        "marker_err_p95_px": float(np.percentile(all_err, 95)),
        "marker_recall_min": float(min(recalls)),
        "contact_iou_depth_min": float(min(ious_depth)),
        "contact_iou_difference_min": float(min(ious_diff)),
        "depth_rmse_over_peak_max": float(max(rmse_frac)),
        "calibration_gradient_rmse": float(calibration.fit_rmse),
    }


def benchmark_tactile(
    *, repeats: int = 5, frames_per_contact: int = 10, n_contacts: int = 24, accuracy: bool = True
) -> dict[str, Any]:
    """Run the perception benchmark; returns the JSON-ready dict (see the module docstring)."""
    import cv2

    from letac.bench.render import benchmark_patches
    from letac.tactile.render import GelSightRenderer

    cv2.setNumThreads(1)
    renderer = GelSightRenderer()
    ref = renderer.reference_frame().image
    patches = list(benchmark_patches(n_contacts))
    frames = [
        renderer.render(p, seq=i, with_truth=False).image
        for i, p in enumerate(q for patch in patches for q in press_ramp(patch, frames_per_contact))
    ]
    calibration = simulated_calibration(renderer)

    stream = TactileFeatureStream()
    main = _time_rounds(stream.update, lambda: stream.reset(ref), frames, repeats)
    n_invalid = sum(0 if stream.update(f).valid else 1 for f in frames)

    depth_stream = TactileFeatureStream(FeatureConfig(contact_source="depth"), calibration=calibration)
    depth_frames = frames[:: max(1, len(frames) // 60)]
    depth = _time_rounds(
        depth_stream.update, lambda: depth_stream.reset(ref), depth_frames, max(1, repeats // 2)
    )

    naive_cfg = ContactConfig(marker_removal="inpaint")

    def naive(image: NDArray[np.uint8]) -> object:
        detect_markers(image)
        return contact_mask_from_difference(difference_image(image, ref, naive_cfg), naive_cfg)

    naive_t = _time_rounds(naive, lambda: None, depth_frames, max(1, repeats // 2))

    result: dict[str, Any] = {
        "frame_shape": [int(ref.shape[0]), int(ref.shape[1])],
        "n_frames": len(frames),
        "repeats": repeats,
        "features_ms_p50": round(main["p50"], 4),
        "features_ms_p99": round(main["p99"], 4),
        "features_cpu_ms_p50": round(main["cpu_p50"], 4),
        "features_cpu_ms_p99": round(main["cpu_p99"], 4),
        "invalid_frames": n_invalid,
        "features_depth_contact_ms_p50": round(depth["p50"], 4),
        "features_depth_contact_ms_p99": round(depth["p99"], 4),
        "naive_detect_inpaint_ms_p50": round(naive_t["p50"], 4),
        "speedup_vs_naive_p50": round(naive_t["p50"] / main["p50"], 2),
        "markers": int(stream.tracker.n_markers),
        "note": "one process, cv2.setNumThreads(1); pin with taskset -c N; medians over repeats",
    }
    if accuracy:
        result["accuracy"] = {k: round(v, 4) for k, v in _accuracy(renderer, calibration, patches).items()}
    return result
