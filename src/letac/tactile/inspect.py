"""Overlay pictures of tactile perception on simulated or real frames (``letac tactile inspect``).

Each frame becomes one PNG of three panels, each twice the frame size: the frame with every
tracked marker and its displacement arrow (valid green, invalid red, arrows drawn
``arrow_gain`` times longer than the motion), the contact mask (tinted, with its outline) and
either the reconstructed depth map (with a calibration) or the marker-free difference image.
A header line gives the file name, c, d and validity. Pixel units throughout.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import atomic_write_bytes
from letac.errors import DataError, InputError
from letac.outputs import claim_output_files
from letac.tactile.depth import DepthCalibration, DepthReconstructor
from letac.tactile.features import FeatureConfig, TactileFeatureStream
from letac.tactile.markers import MarkerTracking, as_u8, check_image
from letac.types import TactileFeatures

__all__ = [
    "IMAGE_SUFFIXES",
    "FrameInspector",
    "InspectedFrame",
    "inspect_frames",
    "load_frame_paths",
    "overlay_panels",
    "read_rgb",
    "real_overlays_picture",
    "simulated_overlays_picture",
    "write_png",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
_SCALE = 2
_HEADER_PX = 22


def read_rgb(path: str | os.PathLike[str]) -> NDArray[np.uint8]:
    """Read an image file as (H, W, 3) uint8 RGB; DataError if it cannot be read."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DataError(f"{path}: cannot read this image file; give PNG or JPEG frames")
    return as_u8(np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)))


def write_png(path: str | os.PathLike[str], rgb: NDArray[np.uint8], *, force: bool = False) -> None:
    """Write an RGB image as PNG atomically; refuse to overwrite without ``force``."""
    p = Path(path)
    claim_output_files(p, force=force)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise DataError(f"{p}: PNG encoding failed")
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(p, buf.tobytes())


def load_frame_paths(inputs: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """Image files named directly, and the image files inside named folders (sorted by name)."""
    paths: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES and q.is_file())
            if not found:
                raise DataError(f"{p}: folder holds no PNG/JPEG frames")
            paths.extend(found)
        elif p.is_file():
            paths.append(p)
        else:
            raise DataError(f"{p}: no such file or folder")
    if not paths:
        raise InputError("no frames given; pass image files or folders of them")
    return paths


@dataclass(frozen=True, eq=False)
class InspectedFrame:
    """One inspected frame: its features, the tracking, the masks and the panel picture (RGB)."""

    name: str
    features: TactileFeatures
    tracking: MarkerTracking | None
    contact_mask: NDArray[np.bool_] | None
    picture: NDArray[np.uint8]


def _up(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    h, w = image.shape[:2]
    return as_u8(cv2.resize(image, (w * _SCALE, h * _SCALE), interpolation=cv2.INTER_NEAREST))


def _full_mask(mask: NDArray[np.bool_] | None, shape: tuple[int, int]) -> NDArray[np.bool_] | None:
    if mask is None:
        return None
    if mask.shape == shape:
        return mask
    small = mask.astype(np.uint8)
    return cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST).astype(bool)


def overlay_panels(
    image: NDArray[np.uint8],
    tracking: MarkerTracking | None,
    reference_px: NDArray[np.float64],
    contact_mask: NDArray[np.bool_] | None,
    third_panel: NDArray[np.uint8],
    header: str,
    *,
    arrow_gain: float = 3.0,
) -> NDArray[np.uint8]:
    """Three panels side by side (markers + arrows | contact mask | ``third_panel``) with a header."""
    markers = _up(image).copy()
    if tracking is not None:
        for (x0, y0), (x1, y1), ok in zip(reference_px, tracking.positions_px, tracking.valid, strict=True):
            colour = (40, 230, 40) if ok else (240, 40, 40)
            start = (round((x1 + 0.5) * _SCALE), round((y1 + 0.5) * _SCALE))
            tip = (
                round((x1 + arrow_gain * (x1 - x0) + 0.5) * _SCALE),
                round((y1 + arrow_gain * (y1 - y0) + 0.5) * _SCALE),
            )
            cv2.circle(markers, start, 3, colour, 1, cv2.LINE_AA)
            if ok and (start != tip):
                cv2.arrowedLine(markers, start, tip, (255, 230, 0), 1, cv2.LINE_AA, tipLength=0.25)
    contact = _up(image).copy()
    if contact_mask is not None:
        m = _up(contact_mask.astype(np.uint8) * 255) > 0
        tint = contact.astype(np.float32)
        tint[m] = 0.45 * tint[m] + 0.55 * np.array([255.0, 60.0, 200.0])
        contact = as_u8(np.clip(tint, 0, 255))
        contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(contact, contours, -1, (255, 255, 255), 1, cv2.LINE_AA)
    third = _up(third_panel)
    row = np.concatenate([markers, contact, third], axis=1)
    head = np.full((_HEADER_PX, row.shape[1], 3), 24, np.uint8)
    cv2.putText(head, header, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (235, 235, 235), 1, cv2.LINE_AA)
    return as_u8(np.concatenate([head, row], axis=0))


def _depth_panel(depth_mm: NDArray[np.float32], max_mm: float | None = None) -> NDArray[np.uint8]:
    top = max_mm if max_mm is not None else max(float(np.percentile(depth_mm, 99.9)), 0.05)
    scaled = np.clip(depth_mm / top * 255.0, 0, 255).astype(np.uint8)
    coloured = cv2.applyColorMap(scaled, cv2.COLORMAP_VIRIDIS)
    panel = as_u8(cv2.cvtColor(coloured, cv2.COLOR_BGR2RGB))
    cv2.putText(panel, f"depth 0-{top:.2f} mm", (4, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1)
    return panel


def _difference_panel(diff: NDArray[np.uint8], shape: tuple[int, int]) -> NDArray[np.uint8]:
    d = (
        diff
        if diff.shape == shape
        else cv2.resize(diff, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
    )
    top = max(float(d.max()), 1.0)
    scaled = np.clip(d.astype(np.float32) / top * 255.0, 0, 255).astype(np.uint8)
    panel = as_u8(cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_MAGMA), cv2.COLOR_BGR2RGB))
    cv2.putText(panel, f"difference 0-{top:.0f}", (4, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1)
    return panel


class FrameInspector:
    """Streaming inspection: the features of each frame from one reference, and its picture.

    The one owner of "frame -> features + overlay picture" for ``letac tactile inspect`` (a list
    of files) and ``letac tactile view`` (a live sensor). The third panel is the depth map when a
    ``calibration`` for this sensor size is given, else the difference image the contact mask
    came from.
    """

    def __init__(
        self,
        reference: NDArray[np.uint8],
        *,
        calibration: DepthCalibration | None = None,
        config: FeatureConfig | None = None,
        arrow_gain: float = 3.0,
    ) -> None:
        ref = check_image(reference, what="reference frame")
        self.shape = (int(ref.shape[0]), int(ref.shape[1]))
        if calibration is not None:
            calibration.check_shape(self.shape)
        self.stream = TactileFeatureStream(config)
        self.stream.reset(ref)
        self.recon = DepthReconstructor(calibration, ref) if calibration is not None else None
        self.arrow_gain = arrow_gain

    def inspect(self, name: str, image: NDArray[np.uint8], time_s: float = 0.0) -> InspectedFrame:
        """Features and picture of the next frame (the header line starts with ``name``)."""
        stream, shape = self.stream, self.shape
        img = check_image(image, shape, what=f"frame {name}")
        feats = stream.update(img, time_s)
        tracking = stream.last_tracking
        mask = _full_mask(stream.last_contact_mask, shape) if feats.valid else None
        if self.recon is not None:
            third = _depth_panel(self.recon.depth_mm(img))
        elif stream.last_difference is not None and feats.valid:
            third = _difference_panel(stream.last_difference, shape)
        else:
            third = np.zeros_like(img)
        if feats.valid:
            header = f"{name}  c={feats.contact_area_px:.0f} px  d={feats.marker_signal_px:.1f} px"
            if tracking is not None:
                header += f"  markers {int(tracking.valid.sum())}/{len(tracking.valid)}"
        else:
            header = f"{name}  INVALID: {feats.reason}"
        picture = overlay_panels(
            img, tracking, stream.tracker.reference_px, mask, third, header[:110], arrow_gain=self.arrow_gain
        )
        return InspectedFrame(
            name=name, features=feats, tracking=tracking, contact_mask=mask, picture=picture
        )


def inspect_frames(
    frames: Sequence[tuple[str, NDArray[np.uint8]]],
    reference: NDArray[np.uint8],
    *,
    calibration: DepthCalibration | None = None,
    config: FeatureConfig | None = None,
    arrow_gain: float = 3.0,
) -> list[InspectedFrame]:
    """Run the streaming features over ``frames`` (in order) from ``reference`` and draw each one
    (:class:`FrameInspector`)."""
    inspector = FrameInspector(reference, calibration=calibration, config=config, arrow_gain=arrow_gain)
    return [inspector.inspect(name, image) for name, image in frames]


#: Object folders of the authors' data shown in the docs picture, one row each.
REAL_PICTURE_OBJECTS = ("3D_printing_1", "hard_rubber", "soft_rubber_1", "gel")


def real_overlays_picture(
    real_dir: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    objects: Sequence[str] = REAL_PICTURE_OBJECTS,
    trial_index: int = 4,
    frame_index: int = 9,
    force: bool = False,
) -> Path:
    """The docs picture of real frames with overlays: one row per object folder.

    Reference: the first frame of the first ``empty`` trial (same sensor, no contact). Each row
    is frame ``frame_index`` of trial ``trial_index`` (sorted by name) of that object, tracked
    from the reference through the trial's earlier frames.
    """
    root = Path(real_dir)
    empty = sorted(p for p in (root / "empty").iterdir() if p.is_dir()) if (root / "empty").is_dir() else []
    if not empty:
        raise DataError(f"{root}: no 'empty' trial folder; point --real-dir at letac-real-dev")
    reference = read_rgb(load_frame_paths([empty[0]])[0])
    rows = []
    for obj in objects:
        trials = sorted(p for p in (root / obj).iterdir() if p.is_dir()) if (root / obj).is_dir() else []
        if not trials:
            raise DataError(f"{root / obj}: no trial folders")
        trial = trials[min(trial_index, len(trials) - 1)]
        paths = load_frame_paths([trial])[: frame_index + 1]
        results = inspect_frames([(f"{obj}/{p.name}", read_rgb(p)) for p in paths], reference)
        rows.append(results[-1].picture)
    picture = as_u8(np.concatenate(rows, axis=0))
    write_png(out, picture, force=force)
    return Path(out)


def simulated_overlays_picture(out: str | os.PathLike[str], *, force: bool = False) -> Path:
    """The docs picture of simulated frames (rigid sphere, box, soft object) with depth panels."""
    from letac.tactile.depth import simulated_calibration
    from letac.tactile.render import GelSightRenderer
    from letac.types import ContactPatch, SurfaceKind, SurfaceSpec

    renderer = GelSightRenderer()
    calib = simulated_calibration(renderer)
    ref = renderer.reference_frame().image
    patches = [
        (
            "rigid sphere R6",
            ContactPatch(
                SurfaceSpec(SurfaceKind.SPHERE, radius_mm=6.0), 0.5, 0.5, 0.0, (1.0, 0.5), (0.3, -0.1)
            ),
        ),
        (
            "rigid box 7x5",
            ContactPatch(
                SurfaceSpec(SurfaceKind.BOX, size_mm=(7.0, 5.0), fillet_mm=1.0, axis_deg=20.0),
                0.45,
                0.45,
                0.0,
                shear_mm=(0.0, 0.3),
            ),
        ),
        (
            "soft (conformity 0.8)",
            ContactPatch(SurfaceSpec(SurfaceKind.SPHERE, radius_mm=20.0), 0.13, 0.64, 0.8),
        ),
    ]
    rows = []
    for i, (name, patch) in enumerate(patches):
        frame = renderer.render(patch, seq=i + 1)
        rows.append(inspect_frames([(name, frame.image)], ref, calibration=calib)[0].picture)
    picture = as_u8(np.concatenate(rows, axis=0))
    write_png(out, picture, force=force)
    return Path(out)
