"""Contact area against simulator truth: IoU on rigid objects by both methods, the streaming
object, and the under-reading of thresholded area on soft objects (the paper's Sec. V effect)."""

from __future__ import annotations

import itertools
from dataclasses import replace
from typing import Any

import cv2
import numpy as np
import pytest

from letac.tactile.contact import (
    ContactConfig,
    MorphologyOptions,
    apply_morphology,
    contact_mask_from_depth,
    contact_mask_from_difference,
    difference_image,
    fill_holes,
)
from letac.tactile.depth import DepthCalibration, DepthReconstructor
from letac.tactile.features import FeatureConfig, TactileFeatureStream
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec


@pytest.fixture(scope="module")
def rigid_frames(renderer: Any) -> list[Any]:
    rng_patches = _rigid(12, seed=0)
    return [renderer.render(p, seq=i + 1) for i, p in enumerate(rng_patches)]


def _rigid(n: int, seed: int) -> list[ContactPatch]:
    rng = np.random.default_rng(seed)
    kinds = (SurfaceKind.SPHERE, SurfaceKind.CYLINDER, SurfaceKind.BOX)
    out = []
    for i in range(n):
        spec = SurfaceSpec(
            kind=kinds[i % 3],
            radius_mm=float(rng.uniform(3.0, 12.0)),
            size_mm=(float(rng.uniform(5.0, 9.0)), float(rng.uniform(4.0, 7.0))),
            fillet_mm=1.0,
            axis_deg=float(rng.uniform(-90.0, 90.0)),
        )
        # grasp-like indentations; a 0.05 mm depth threshold cannot see the outer ring of a
        # sphere's contact where it is shallower than that: IoU <= 1 - 0.05 / depth
        depth = float(rng.uniform(0.35, 0.7))
        out.append(
            ContactPatch(
                surface=spec,
                gel_depth_mm=depth,
                squeeze_mm=depth,
                conformity=0.0,
                center_mm=(float(rng.uniform(-2.0, 2.0)), float(rng.uniform(-1.5, 1.5))),
                shear_mm=(float(rng.normal(0, 0.2)), float(rng.normal(0, 0.2))),
            )
        )
    return out


def test_depth_threshold_iou_on_rigid_objects(
    renderer: Any, sim: Any, calibration: DepthCalibration, rigid_frames: list[Any]
) -> None:
    """Issue figure: IoU >= 0.85 on every rigid object, depth thresholded at the paper's 0.05 mm."""
    recon = DepthReconstructor(calibration, renderer.reference_frame().image)
    ious = [
        sim.iou(contact_mask_from_depth(recon.depth_mm(f.image)), f.truth.contact_mask) for f in rigid_frames
    ]
    assert min(ious) >= 0.85, np.round(ious, 3)


def test_difference_image_iou_on_rigid_objects(renderer: Any, sim: Any, rigid_frames: list[Any]) -> None:
    """Markers inpainted (as in the paper) or closed away: IoU >= 0.85 on every object."""
    ref = renderer.reference_frame().image
    for removal in ("inpaint", "closing"):
        cfg = ContactConfig(marker_removal=removal)
        ious = [
            sim.iou(
                contact_mask_from_difference(difference_image(f.image, ref, cfg), cfg), f.truth.contact_mask
            )
            for f in rigid_frames
        ]
        assert min(ious) >= 0.85, (removal, np.round(ious, 3))


def test_stream_contact_area_on_rigid_objects(renderer: Any, sim: Any, rigid_frames: list[Any]) -> None:
    """The streaming object's c (half-resolution difference image) tracks the true area."""
    stream = TactileFeatureStream()
    stream.reset(renderer.reference_frame().image)
    ious, ratios = [], []
    for f in rigid_frames:
        feats = stream.update(f.image)
        assert feats.valid, feats.reason
        ratios.append(feats.contact_area_px / float(f.truth.contact_mask.sum()))
        mask = cv2.resize(
            stream.last_contact_mask.astype(np.uint8),
            (f.image.shape[1], f.image.shape[0]),
            interpolation=cv2.INTER_NEAREST,
        ).astype(bool)
        ious.append(sim.iou(mask, f.truth.contact_mask))
    assert min(ious) >= 0.85, np.round(ious, 3)
    assert 0.9 <= float(np.median(ratios)) <= 1.1, np.round(ratios, 2)
    # no contact: (almost) no area
    assert stream.update(renderer.render(None, seq=5).image).contact_area_px < 50


def test_stream_with_depth_contact(
    renderer: Any, sim: Any, calibration: DepthCalibration, rigid_frames: list[Any]
) -> None:
    stream = TactileFeatureStream(FeatureConfig(contact_source="depth"), calibration=calibration)
    stream.reset(renderer.reference_frame().image)
    f = rigid_frames[0]
    feats = stream.update(f.image)
    assert feats.valid
    assert feats.contact_area_px == pytest.approx(float(f.truth.contact_mask.sum()), rel=0.15)


def _soft_press(conformity: float, contact_radius_mm: float = 5.0) -> ContactPatch:
    """An object of curvature 20 mm squeezed until its true contact radius is ``contact_radius_mm``.

    The squeeze (object + gel approach) fixes the contact; the gel's share of it shrinks as the
    object gets softer (springs in series), which is what 'conformity' expresses.
    """
    radius = 20.0
    squeeze = radius - np.sqrt(radius**2 - contact_radius_mm**2)
    gel_depth = squeeze * (1.0 - conformity)
    return ContactPatch(
        surface=SurfaceSpec(kind=SurfaceKind.SPHERE, radius_mm=radius),
        gel_depth_mm=float(gel_depth),
        squeeze_mm=float(squeeze),
        conformity=conformity,
    )


def test_soft_objects_under_read_thresholded_area(renderer: Any, calibration: DepthCalibration) -> None:
    """The paper's Sec. V effect, shown and bounded: for the same true contact, the area seen by
    thresholding depth at 0.05 mm falls as the object gets softer; a rigid object reads >= 85 % of
    its true area, an object at conformity 0.8 reads at most 80 % of it (yet still some of it)."""
    ref = renderer.reference_frame().image
    recon = DepthReconstructor(calibration, ref)
    ratios = []
    for i, conformity in enumerate((0.0, 0.4, 0.8, 0.9)):
        frame = renderer.render(_soft_press(conformity), seq=20 + i)
        true_area = float(frame.truth.contact_mask.sum())
        seen = float(contact_mask_from_depth(recon.depth_mm(frame.image)).sum())
        ratios.append(seen / true_area)
    assert ratios[0] >= 0.85, ratios
    assert ratios[2] <= 0.80, ratios
    assert all(a >= b - 0.03 for a, b in itertools.pairwise(ratios)), ratios  # non-increasing
    assert ratios[-1] < ratios[0] - 0.2, ratios


def test_fill_holes_and_morphology() -> None:
    ring = np.zeros((40, 40), np.uint8)
    cv2.circle(ring, (20, 20), 10, 1, 2)
    filled = fill_holes(ring)
    assert filled[20, 20] == 1 and filled[0, 0] == 0
    mask = np.zeros((40, 40), bool)
    mask[5:15, 5:15] = True
    mask[30, 30] = True  # speckle
    out = apply_morphology(mask, MorphologyOptions(open_px=3, close_px=0, erode_px=0))
    assert not out[30, 30] and out[10, 10]
    two = np.zeros((40, 40), bool)
    two[2:6, 2:6] = True
    two[20:35, 20:35] = True
    largest = apply_morphology(two, replace(MorphologyOptions(), erode_px=0, keep_largest=True))
    assert not largest[3, 3] and largest[27, 27]


def test_depth_mask_refuses_nan() -> None:
    from letac.errors import InputError

    with pytest.raises(InputError):
        contact_mask_from_depth(np.full((10, 10), np.nan))
