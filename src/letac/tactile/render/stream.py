"""Incremental GelSight rendering of a frame sequence (a simulated sensor's video stream).

A grasp changes little from one 60 Hz frame to the next: the object keeps its pose, the grip
force relaxes by a fraction of a percent, the shear follows the arm. :class:`GelSightStream`
renders each frame like :meth:`GelSightRenderer.render`, from the same (cached) gel geometry and
the same marker displacements, but keeps its canvases from the previous frame and redoes only
what changed:

* the shading (slope look-up, upsampling, adding onto the gel) is redone only when the colour it
  would add could differ by more than ``shading_tolerance_dn`` from the shading on the canvas
  somewhere (bound below);
* a marker dot is redrawn only when its quantised position (1/8 px) changed or the shading under
  it was redone; the rest of the canvas stays;
* the sensor noise (bank frame ``seq % N``) is added last, as in :meth:`render`; the truth is
  the renderer's.

So a frame differs from ``GelSightRenderer.render`` of the same patch and ``seq`` only where the
kept shading is off, by at most ``shading_tolerance_dn`` before rounding: by at most one grey
level for a tolerance below 1 (default 0.5). The output depends on the frames before it only
through that tolerance, and the same sequence gives the same frames bit for bit.

Bound used to keep the shading (symbol -> code name -> unit):

=================  ===========================  ==========================================
symbol             code name                    unit
=================  ===========================  ==========================================
m = c + k f D phi  ``maps``                     table cells, shading-table coordinates
f                  ``share``                    -, the gel's depth share (depth = f phi)
D phi              ``sobel_max``                mm, central difference of phi (largest)
k                  ``_lut_scale / (2 p)``       cells per mm of depth difference
L_x, L_y           ``_lut_step_x/y``            DN per table cell (largest neighbour step)
e                  ``offset_dn``                DN, known error of a reference state
tau                ``shading_tolerance_dn``     DN
=================  ===========================  ==========================================

The table is interpolated bilinearly, so the colour moves by at most L_x |dm_x| + L_y |dm_y|.
For the geometry the kept shading was checked against, another share f' moves the maps by
k |f' - f| D phi: the shading is kept while e + k |f' - f| (L_x D_x phi + L_y D_y phi) <= tau.
Otherwise (or for another geometry) the new maps are compared with the kept ones: kept if
L_x max|dm_x| + L_y max|dm_y| <= tau (that state becomes the reference, e the measured value),
else redone.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.tactile.render.config import RenderConfig
from letac.tactile.render.gel_field import GelGeometry
from letac.tactile.render.renderer import GelSightRenderer, _Canvases
from letac.types import ContactPatch, TactileFrame

__all__ = ["GelSightStream"]


@dataclass
class _KeptShading:
    """The shading on the canvases: the slope maps it was made from, and a reference state
    (geometry, share) whose shading is known to lie within ``offset_dn`` of it."""

    map_x: NDArray[np.float32]
    map_y: NDArray[np.float32]
    geometry: GelGeometry
    share: float
    offset_dn: float


class GelSightStream(GelSightRenderer):
    """A :class:`GelSightRenderer` that renders a sequence of frames incrementally.

    Use one stream per sensor and episode (``GelSightStream.from_renderer(renderer)``, or
    ``GelSightStream(config)``);
    :meth:`reset` forgets the previous frames. :meth:`render` has the renderer's signature and
    results within one grey level of it (see the module docstring); :meth:`reference_frame` is
    the renderer's.
    """

    def __init__(self, config: RenderConfig | None = None, *, shading_tolerance_dn: float = 0.5) -> None:
        """Precompute the static optics for ``config`` and start with no previous frame."""
        super().__init__(config)
        self._init_stream(shading_tolerance_dn)

    @classmethod
    def from_renderer(
        cls, renderer: GelSightRenderer, *, shading_tolerance_dn: float = 0.5
    ) -> GelSightStream:
        """A stream sharing ``renderer``'s precomputed tables (read-only) and caches."""
        stream = cls.__new__(cls)
        stream.__dict__.update(
            {k: v for k, v in renderer.__dict__.items() if k not in ("_canvases", "_kept")}
        )
        stream._init_stream(shading_tolerance_dn)
        return stream

    def _init_stream(self, shading_tolerance_dn: float) -> None:
        require(
            0.0 <= shading_tolerance_dn < 1.0,
            f"shading_tolerance_dn must be in [0, 1) DN, got {shading_tolerance_dn}",
        )
        self._tolerance_dn = float(shading_tolerance_dn)
        # colour change per table cell along each axis, the worst over the table and channels
        lut = self._lut[..., :3]
        self._lut_step_x = float(np.abs(np.diff(lut, axis=1)).max())
        self._lut_step_y = float(np.abs(np.diff(lut, axis=0)).max())
        self.reset()

    @property
    def shading_tolerance_dn(self) -> float:
        """Largest colour error (DN, before rounding) the kept shading may have."""
        return self._tolerance_dn

    def stream(self, shading_tolerance_dn: float = 0.5) -> GelSightStream:
        """A new, independent stream on the same tables."""
        return GelSightStream.from_renderer(self, shading_tolerance_dn=shading_tolerance_dn)

    def reset(self) -> None:
        """Forget the previous frames (the next contact frame is drawn from scratch)."""
        shaded, marked = self._clean_base.copy(), self._clean_rest.copy()
        self._canvases = _Canvases(
            shaded=shaded,
            marked=marked,
            eighths=self._ref_eighths,
            shift=0,
            region=None,
            square_views=(self._dots.squares(marked), self._dots.squares(shaded)),
        )
        self._kept: _KeptShading | None = None

    def reference_frame(self) -> TactileFrame:
        """The no-contact frame (seq 0); the stream's state is not touched."""
        return GelSightRenderer.render(self, None, seq=0)

    def render(
        self, patch: ContactPatch | None, *, time_s: float = 0.0, seq: int = 0, with_truth: bool = True
    ) -> TactileFrame:
        """The next frame of the sequence: ``patch`` (``None``: no contact) with bank noise
        ``seq % N``; the truth (exact) when ``with_truth``."""
        contact = self._touching_contact(patch)
        if contact is None or patch is None:
            # no contact: the plain frame; the canvases stay for when the contact returns
            return self._finish(self._clean_rest, patch, seq, time_s, self._zero_disp, None, with_truth)
        disp = self._gel.marker_displacement_px(patch, contact)
        geometry = contact.geometry
        canvases = self._canvases
        touched: tuple[int, int, int, int] | None = None
        maps = self._maps_if_shading_changed(geometry, contact.share)
        if maps is not None:
            touched = self._shade_into(canvases, geometry, maps)
            self._kept = _KeptShading(maps[0], maps[1], geometry, contact.share, 0.0)
        self._place_markers(canvases, disp, geometry.region, touched)
        return self._finish(canvases.marked, patch, seq, time_s, disp, contact, with_truth)

    @staticmethod
    def _sobel_max(geometry: GelGeometry) -> tuple[float, float]:
        """Largest central differences of the geometry's phi along x and y (mm), computed once."""
        if geometry.sobel_max is None:
            phi = geometry.phi
            geometry.sobel_max = (
                float(np.abs(cv2.Sobel(phi, cv2.CV_32F, 1, 0, ksize=1)).max()),
                float(np.abs(cv2.Sobel(phi, cv2.CV_32F, 0, 1, ksize=1)).max()),
            )
        return geometry.sobel_max

    def _maps_if_shading_changed(
        self, geometry: GelGeometry, share: float
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]] | None:
        """New slope maps when the shading must be redone; None when the kept shading is within
        the tolerance of this frame's everywhere (module docstring)."""
        kept = self._kept
        if kept is None or kept.geometry.box != geometry.box:
            return self._slope_maps(geometry, share)
        if kept.geometry is geometry:
            # same gel geometry, another depth share: the maps scale by the share
            scale = self._lut_scale / (2.0 * self._work_pitch_mm) * abs(share - kept.share)
            sx, sy = self._sobel_max(geometry)
            bound = kept.offset_dn + scale * (self._lut_step_x * sx + self._lut_step_y * sy)
            if bound <= self._tolerance_dn:
                return None
        map_x, map_y = self._slope_maps(geometry, share)
        change_x = float(cv2.norm(map_x, kept.map_x, cv2.NORM_INF))
        change_y = float(cv2.norm(map_y, kept.map_y, cv2.NORM_INF))
        offset = self._lut_step_x * change_x + self._lut_step_y * change_y
        if offset <= self._tolerance_dn:
            # still within the tolerance: measure later frames against this one
            kept.geometry, kept.share, kept.offset_dn = geometry, share, offset
            return None
        return map_x, map_y
