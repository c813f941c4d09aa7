"""Writing rendered frames and their ground truth to files (PNG picture and NPZ arrays).

The truth picture puts the frame with marker displacement arrows (drawn five times longer than
they are) beside a colour map of the gel depth with the contact outline, so a person can check
at a glance that the markers, the dent and the image agree.
"""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import atomic_write_bytes
from letac.errors import DataError, InputError
from letac.types import TactileFrame

__all__ = ["ARROW_SCALE", "save_frame_png", "save_truth", "truth_picture"]

#: Marker displacement arrows are drawn this many times their length.
ARROW_SCALE = 5.0


def _encode_png(path: Path, rgb: NDArray[np.uint8]) -> None:
    ok, data = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise DataError(f"{path}: PNG encoding failed")
    atomic_write_bytes(path, data.tobytes())


def save_frame_png(path: str | Path, image: NDArray[np.uint8]) -> None:
    """Write an RGB uint8 frame as PNG (atomically)."""
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(f"expected an (H, W, 3) uint8 image, got {image.shape} {image.dtype}")
    _encode_png(Path(path), image)


def truth_picture(frame: TactileFrame) -> NDArray[np.uint8]:
    """Frame with marker arrows (left) and depth map with contact outline (right), RGB uint8."""
    truth = frame.truth
    if truth is None:
        raise InputError("the frame carries no ground truth; render it with with_truth=True")
    left = frame.image.copy()
    for (x0, y0), (x1, y1), visible in zip(
        truth.marker_ref_px, truth.marker_px, truth.marker_visible, strict=True
    ):
        if not visible:
            continue
        tip = (round(x0 + ARROW_SCALE * (x1 - x0)), round(y0 + ARROW_SCALE * (y1 - y0)))
        cv2.arrowedLine(left, (round(x0), round(y0)), tip, (255, 40, 40), 1, cv2.LINE_AA, tipLength=0.3)
    depth = truth.depth_mm
    peak = max(float(np.abs(depth).max()), 1e-6)
    scaled = np.clip(128.0 + 127.0 * depth / peak, 0.0, 255.0).astype(np.uint8)
    right = cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
    contours, _ = cv2.findContours(
        truth.contact_mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
    )
    cv2.drawContours(right, contours, -1, (255, 255, 255), 1)
    cv2.putText(
        right, f"depth, peak {peak:.3f} mm", (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1
    )
    cv2.putText(
        left, f"markers x{ARROW_SCALE:g}", (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1
    )
    gap = np.full((left.shape[0], 4, 3), 255, dtype=np.uint8)
    return np.hstack([left, gap, right])


def save_truth(png_path: str | Path, npz_path: str | Path, frame: TactileFrame) -> None:
    """Write the truth picture (PNG) and the truth arrays (NPZ: contact_mask, depth_mm,
    marker_ref_px, marker_px, marker_visible, normal_force_n, shear_force_n)."""
    truth = frame.truth
    if truth is None:
        raise InputError("the frame carries no ground truth; render it with with_truth=True")
    _encode_png(Path(png_path), truth_picture(frame))
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer,
        contact_mask=truth.contact_mask,
        depth_mm=truth.depth_mm,
        marker_ref_px=truth.marker_ref_px,
        marker_px=truth.marker_px,
        marker_visible=truth.marker_visible,
        normal_force_n=np.float64(truth.normal_force_n),
        shear_force_n=np.asarray(truth.shear_force_n, dtype=np.float64),
    )
    atomic_write_bytes(Path(npz_path), buffer.getvalue())
