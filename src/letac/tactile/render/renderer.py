"""Fast GelSight-type tactile image renderer with ground truth (DESIGN.md section 6).

Pipeline per frame (all static parts precomputed in :class:`GelSightRenderer`):

1. Indentation: the object surface height h (``shapes``) over a bounding box of the
   contact; gel and object act as springs in series, so the gel takes the share
   ``gel_depth / squeeze`` of the local approach: d = (d_g / delta) * max(delta - h, 0).
   A soft object (high conformity) therefore leaves a wide, shallow dent.
2. Gel skirt: the gel is a continuum, so around the contact it drapes; d_s = G_sigma * d with the
   contact re-imposed (d_f = max(d, d_s)); for conforming objects the rim itself is softened
   (d_f blends towards d_s by the conformity) and sigma grows with conformity. Every step scales
   with the share, so steps 1-2 are done at unit share (phi) and cached per pose, box and
   approach resolved to 0.5 % (``_APPROACH_STEP``): d_f = share * phi.
3. Shading: slopes of z = -d_f through a three-light table (``optics.shading_lut``), added
   to the clean (noise-free) gel image. The optics run on a grid ``optics_downsample`` times
   coarser than the image and are upsampled (the real sensor's optics are blurrier than that).
4. Markers: the gel surface moves tangentially by the shear (uniform in the stick zone, lagging in
   the Cattaneo-Mindlin slip annulus, decaying outside the contact over ``shear_decay_mm``) and
   radially by the bulge of squeezed, incompressible gel (u_b = -beta grad(G * d_f)). Both fields
   are evaluated at the marker centres only and the markers are stamped as dots (1/8 px phases).
5. Noise: sensor noise from a pre-drawn bank (frame ``seq`` uses entry ``seq % N``) is added
   last, over the dots too, as in a camera (the real frames show the same temporal noise in the
   dots as on the gel). Deterministic: the same patch and ``seq`` give the same frame.

Steps 1, 2 and the marker field of step 4 are :class:`letac.tactile.render.gel_field.GelField`
(with a domed pad, the gap of step 1 also holds the dome's sag about the contact point); this
module shades, stamps the dots, adds the noise and makes the truth.

:class:`letac.tactile.render.stream.GelSightStream` renders frame sequences incrementally on
the same tables (within one grey level of :meth:`GelSightRenderer.render`).

Symbol table (paper / DESIGN symbol -> code name -> unit); the gel's symbols (delta, d_g,
kappa, R_d, sigma_s, u_t, c / a, L_t, q, beta, sigma_b) are :mod:`letac.tactile.render.gel_field`'s:

=================  ===========================  ==========================================
symbol             code name                    unit
=================  ===========================  ==========================================
d(x, y)            ``depth_mm``                 mm, gel indentation (truth)
p                  ``mm_per_px``                mm per output pixel (x; ``mm_per_px_y`` for y)
d_g / delta        ``share``                    -, the gel's share of the approach
phi                ``GelGeometry.phi``          mm, gel surface depth at unit share (shaded)
=================  ===========================  ==========================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.tactile.render.config import RenderConfig
from letac.tactile.render.dots import DotStamper
from letac.tactile.render.gel_field import GelContact, GelField, GelGeometry, OpticsGrid
from letac.tactile.render.optics import (
    DEFAULT_LIGHTS,
    LUT_SIZE,
    LUT_SLOPE_RANGE,
    background_image,
    channel_lights,
    marker_stamp_table,
    shading_lut,
)
from letac.types import NEAR_GAP_MAX_MM, ContactPatch, TactileFrame, TactileTruth

__all__ = ["GelSightRenderer"]

_MARKER_PHASE_BITS = 3
_MARKER_PHASES = 1 << _MARKER_PHASE_BITS
#: Target pitch of the marker-field grid (shear, partial slip, bulge), mm.
_FIELD_PITCH_MM = 0.25


@dataclass
class _Canvases:
    """A frame under construction: the shaded clean gel, the same with the dots, where the dots
    are drawn (centres in eighths of a pixel; an array that is not writeable is shared and
    replaced, never changed) and how far their anchors are from the reference (``shift``, px,
    :class:`letac.tactile.render.dots.DotStamper`), and the canvas box (x0, x1, y0, y1,
    unpadded) that is shaded (None: plain gel everywhere); ``square_views``: the window views
    (:meth:`letac.tactile.render.dots.DotStamper.squares`) of ``marked`` and ``shaded``, made
    once."""

    shaded: NDArray[np.uint8]
    marked: NDArray[np.uint8]
    eighths: NDArray[np.int64]
    shift: int
    region: tuple[int, int, int, int] | None
    square_views: tuple[NDArray[np.uint8], NDArray[np.uint8]] | None = None


class GelSightRenderer:
    """Renders GelSight-type RGB frames with ground truth from :class:`letac.types.ContactPatch`.

    Construction precomputes every static part (coordinate grids, the clean gel image with and
    without the reference marker dots, shading table, marker stamps, a bank of noise frames),
    about 0.1-0.2 s; a frame then costs well under a millisecond on one core: only the contact's
    bounding box is shaded, only markers that move or lie in that box are redrawn, and the gel
    geometry of a pose is reused while the approach stays within its resolution. Rendering is
    deterministic: the same patch and ``seq`` give the same image bit for bit. For a frame
    sequence (a simulated sensor) use :meth:`stream`.
    """

    def __init__(self, config: RenderConfig | None = None) -> None:
        """Precompute the static optics for ``config`` (defaults: GelSight Mini, 240 x 320)."""
        self.config: RenderConfig = config if config is not None else RenderConfig()
        cfg = self.config
        # Internal square-pixel canvas; anisotropic outputs are resized at the end.
        pitch = min(cfg.mm_per_px, cfg.pitch_y_mm)
        field_h_mm, field_w_mm = cfg.field_mm
        self._pitch_mm = pitch
        self._height = max(round(field_h_mm / pitch), 16)
        self._width = max(round(field_w_mm / pitch), 16)
        self._resize_output = (self._height, self._width) != (cfg.height_px, cfg.width_px)
        self._out_scale_x = cfg.width_px / self._width
        self._out_scale_y = cfg.height_px / self._height
        ds = cfg.optics_downsample
        self._ds = ds
        self._work_h = -(-self._height // ds)
        self._work_w = -(-self._width // ds)
        self._work_pitch_mm = pitch * ds
        # mm coordinates (from the pad centre) of the optics-grid pixel centres.
        centre_x = (self._width - 1) / 2.0
        centre_y = (self._height - 1) / 2.0
        wx = (np.arange(self._work_w, dtype=np.float64) * ds + (ds - 1) / 2.0 - centre_x) * pitch
        wy = (np.arange(self._work_h, dtype=np.float64) * ds + (ds - 1) / 2.0 - centre_y) * pitch
        self._work_x_mm = wx.astype(np.float32)
        self._work_y_mm = wy.astype(np.float32)
        self._centre_px = (centre_x, centre_y)
        # Marker-field grid: the optics grid decimated to about _FIELD_PITCH_MM.
        self._field_stride = max(round(_FIELD_PITCH_MM / self._work_pitch_mm), 1)
        st = self._field_stride
        self._field_h = -(-self._work_h // st)
        self._field_w = -(-self._work_w // st)

        # 4-channel table: OpenCV's vectorised remap path is about twice as fast as for 3 channels
        lights = DEFAULT_LIGHTS if cfg.colour_response_dn is None else channel_lights(cfg.colour_response_dn)
        lut3 = shading_lut(cfg.light_gain, cfg.light_rotation_deg, lights)
        self._lut = np.ascontiguousarray(np.concatenate([lut3, np.zeros_like(lut3[..., :1])], axis=2))
        self._lut_centre = (LUT_SIZE - 1) / 2.0
        self._lut_scale = self._lut_centre / LUT_SLOPE_RANGE

        # Marker stamps; the canvas is padded so that stamps never leave it.
        stamps, offsets = marker_stamp_table(cfg.marker_radius_mm, pitch, _MARKER_PHASES)
        half = int(offsets[-1])
        self._stamp_half = half
        self._pad = half + 1
        self._padded_w = self._width + 2 * self._pad
        self._padded_h = self._height + 2 * self._pad
        self._anchor_lo = np.full(2, half, dtype=np.float32)
        self._anchor_hi = np.array(
            [self._padded_w - half - 1.0, self._padded_h - half - 1.0], dtype=np.float32
        )
        self._draw_enabled = cfg.marker_darkness > 0.0 and cfg.marker_radius_mm > 0.0

        self._marker_ref_int = self._marker_grid_px()
        self._ref_eighths = self._eighths(self._marker_ref_int)
        self._ref_eighths.setflags(write=False)
        self._dots = DotStamper(
            stamps,
            cfg.marker_darkness,
            cfg.marker_rgb,
            (self._padded_h, self._padded_w),
            self._ref_eighths,
        )
        ref_out = self._marker_ref_int.copy()
        ref_out[:, 0] = (ref_out[:, 0] + 0.5) * self._out_scale_x - 0.5
        ref_out[:, 1] = (ref_out[:, 1] + 0.5) * self._out_scale_y - 0.5
        ref_out.setflags(write=False)
        #: (K, 2) reference marker centres (x, y) in output pixels.
        self.marker_ref_px: NDArray[np.float32] = ref_out
        self._zero_disp = np.zeros_like(self._marker_ref_int)
        grid = OpticsGrid(
            pitch_mm=pitch,
            width=self._width,
            height=self._height,
            downsample=ds,
            work_w=self._work_w,
            work_h=self._work_h,
            work_pitch_mm=self._work_pitch_mm,
            work_x_mm=self._work_x_mm,
            work_y_mm=self._work_y_mm,
            field_stride=st,
            field_h=self._field_h,
            field_w=self._field_w,
        )
        #: The gel's dent and tangential field for a contact (geometry caches shared by streams).
        self._gel = GelField(cfg, grid, self._marker_ref_int)
        half_stamp = self._stamp_half + 1
        ref = self._marker_ref_int
        self._ref_reach = (
            ref[:, 0] + half_stamp,
            ref[:, 0] - half_stamp,
            ref[:, 1] + half_stamp,
            ref[:, 1] - half_stamp,
        )
        self._overlap_key: tuple[int, int, int, int] | None = None
        self._overlap_mask = (np.zeros(ref.shape[0], dtype=np.bool_), False)
        background = background_image(
            self._padded_h,
            self._padded_w,
            cfg.background_rgb,
            cfg.background_gain,
            cfg.vignette_strength,
            cfg.edge_tints_rgb,
            cfg.edge_tint_width_frac,
        )
        rng = np.random.default_rng(cfg.noise_seed)
        if cfg.background_texture_dn > 0.0:
            # the gel's own blotchy, fixed pattern (uneven coating and illumination), ~1-3 mm
            white = rng.standard_normal((self._padded_h, self._padded_w, 3)).astype(np.float32)
            blotch = np.asarray(
                cv2.GaussianBlur(white, (0, 0), 1.2 / pitch, borderType=cv2.BORDER_REFLECT), dtype=np.float32
            )
            blotch *= np.float32(cfg.background_texture_dn) / max(float(blotch.std()), 1e-6)
            background = background + blotch
        # Noise-free canvases: the gel (background) and the gel with the markers at rest. A frame
        # is composed on these and the sensor noise is added last, as in the camera.
        clean_base = np.clip(np.rint(background), 0, 255).astype(np.uint8)
        clean_base.setflags(write=False)
        self._clean_base = clean_base
        # float copy: adding a float shading to a float gel is OpenCV's fast path (same result)
        clean_base_f32 = clean_base.astype(np.float32)
        clean_base_f32.setflags(write=False)
        self._clean_base_f32 = clean_base_f32
        clean_rest = clean_base.copy()
        if self._draw_enabled:
            self._dots.stamp(clean_rest, clean_base, self._ref_eighths, squares=self._dots.squares_safe(0))
        clean_rest.setflags(write=False)
        self._clean_rest = clean_rest
        # Noise bank (whole DN, over the visible canvas), split into its positive and negative
        # parts so that adding it is two saturating uint8 passes. The N frames are windows of one
        # long draw at shuffled offsets, a stride of 11 rows and 7 pixels and a channel apart.
        n_bank = cfg.noise_bank_size
        frame_len = self._height * self._width * 3
        stride = 3 * (self._width * 11 + 7) + 1
        offsets = rng.permutation(n_bank) * stride
        length = frame_len + (n_bank - 1) * stride
        draw = rng.standard_normal(length, dtype=np.float32) * np.float32(cfg.noise_std)
        whole = np.clip(np.rint(draw), -255, 255)
        up_flat = np.maximum(whole, 0).astype(np.uint8)
        down_flat = np.maximum(-whole, 0).astype(np.uint8)
        up_flat.setflags(write=False)
        down_flat.setflags(write=False)
        frame_shape = (self._height, self._width, 3)
        self._noise_up = [up_flat[o : o + frame_len].reshape(frame_shape) for o in offsets]
        self._noise_down = [down_flat[o : o + frame_len].reshape(frame_shape) for o in offsets]

    def _marker_grid_px(self) -> NDArray[np.float32]:
        """Reference marker centres on the internal canvas (x, y) px, float32 (K, 2)."""
        cfg = self.config
        pitch = cfg.marker_pitch_mm
        field_h_mm, field_w_mm = cfg.field_mm
        n_cols = max(math.floor(field_w_mm / pitch + 1e-9), 1)
        n_rows = max(math.floor(field_h_mm / pitch + 1e-9), 1)
        xs_mm = (np.arange(n_cols) - (n_cols - 1) / 2.0) * pitch
        ys_mm = (np.arange(n_rows) - (n_rows - 1) / 2.0) * pitch
        self._marker_rows, self._marker_cols = n_rows, n_cols
        x0 = xs_mm[0] / self._pitch_mm + self._centre_px[0] + cfg.marker_offset_px[0] / self._out_scale_x
        y0 = ys_mm[0] / self._pitch_mm + self._centre_px[1] + cfg.marker_offset_px[1] / self._out_scale_y
        self._grid_origin_out = (
            (x0 + 0.5) * self._out_scale_x - 0.5,
            (y0 + 0.5) * self._out_scale_y - 0.5,
            pitch / self._pitch_mm * self._out_scale_x,
            pitch / self._pitch_mm * self._out_scale_y,
        )
        gx, gy = np.meshgrid(xs_mm, ys_mm)
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        if cfg.marker_jitter_mm > 0.0:
            rng = np.random.default_rng(cfg.marker_seed)
            pts = pts + rng.normal(0.0, cfg.marker_jitter_mm, size=pts.shape)
        px = pts / self._pitch_mm
        px[:, 0] += self._centre_px[0] + cfg.marker_offset_px[0] / self._out_scale_x
        px[:, 1] += self._centre_px[1] + cfg.marker_offset_px[1] / self._out_scale_y
        return px.astype(np.float32)

    def _eighths(self, centres_px: NDArray[np.float32]) -> NDArray[np.int64]:
        """Dot centres on the padded canvas rounded to 1/8 px, (K, 2) integers (x, y) in eighths.

        The whole part (>> 3) is the stamp's anchor pixel, the remainder (& 7) its sub-pixel
        phase. Centres are clamped to the padded canvas so that a marker pushed far outside the
        view is drawn (invisibly) in the padding, not out of bounds.
        """
        padded = centres_px + np.float32(self._pad)
        # np.maximum / np.minimum in place: the same as np.clip, without its Python wrapper
        np.maximum(padded, self._anchor_lo, out=padded)
        np.minimum(padded, self._anchor_hi, out=padded)
        padded *= np.float32(_MARKER_PHASES)
        return np.rint(padded, out=padded).astype(np.int64)

    # ------------------------------------------------------------------ public API
    def reference_frame(self) -> TactileFrame:
        """The no-contact frame (seq 0), as a marker tracker's reference."""
        return self.render(None, seq=0)

    def render(
        self, patch: ContactPatch | None, *, time_s: float = 0.0, seq: int = 0, with_truth: bool = True
    ) -> TactileFrame:
        """Render one frame of ``patch`` (``None``: no contact); noise is bank frame ``seq % N``.

        With ``with_truth`` the frame carries :class:`letac.types.TactileTruth` (contact mask,
        depth in mm, marker reference and current positions in output pixels, visibility,
        forces); without it, the frame is a little faster to make. Stateless: the same patch and
        ``seq`` give the same image bit for bit (see :meth:`stream` for sequences).
        """
        contact = self._touching_contact(patch)
        if contact is None or patch is None:
            return self._finish(self._clean_rest, patch, seq, time_s, self._zero_disp, None, with_truth)
        disp = self._gel.marker_displacement_px(patch, contact)
        geometry = contact.geometry
        x0, x1, y0, y1 = geometry.region
        eighths = self._dot_targets(disp, geometry.region)
        dots = self._dots
        if self._draw_enabled:
            redraw = (eighths != self._ref_eighths).any(axis=1) | self._overlapping(geometry.region)[0]
            draw_all = 2 * int(np.count_nonzero(redraw)) > redraw.size
            squares = dots.squares_safe(dots.shift(eighths))
        else:
            redraw, draw_all = np.zeros(self._ref_eighths.shape[0], dtype=np.bool_), False
            squares = False
        if draw_all:
            canvas = self._clean_base.copy()  # all dots are drawn below
        else:
            canvas = self._clean_rest.copy()  # the dots at rest, but those that move or get shaded
            dots.stamp(canvas, self._clean_base, self._ref_eighths[redraw], erase=True, squares=squares)
        pad = self._pad
        view = (slice(pad + y0, pad + y1), slice(pad + x0, pad + x1))
        cv2.add(
            self._clean_base_f32[view],
            self._shading(geometry, contact.share),
            dst=canvas[view],
            dtype=cv2.CV_8U,
        )
        if self._draw_enabled and (draw_all or redraw.any()):
            dots.stamp(canvas, canvas, eighths if draw_all else eighths[redraw], squares=squares)
        return self._finish(canvas, patch, seq, time_s, disp, contact, with_truth)

    def marker_field_px(self, patch: ContactPatch | None) -> NDArray[np.float32]:
        """The gel surface's tangential displacement at the marker grid, in output pixels,
        (rows, cols, 2) as (dx, dy): shear with partial slip plus bulge, as the dots move.

        The grid is the one :meth:`marker_grid_shape` names (row-major, as the markers are laid
        out; exact where ``marker_jitter_mm`` is 0). A sensor profile warps its real background
        by this field (``letac.tactile.render.sensor``); zero without contact.
        """
        rows, cols = self.marker_grid_shape
        contact = self._touching_contact(patch)
        if contact is None or patch is None:
            return np.zeros((rows, cols, 2), dtype=np.float32)
        disp = self._gel.marker_displacement_px(patch, contact).copy()
        disp[:, 0] *= np.float32(self._out_scale_x)
        disp[:, 1] *= np.float32(self._out_scale_y)
        return disp.reshape(rows, cols, 2)

    def covered_fraction(self, patch: ContactPatch | None, gap_mm: float) -> float:
        """Fraction (0..1) of the view over which the object of ``patch`` lies within ``gap_mm``
        of the gel (:meth:`letac.tactile.render.gel_field.GelField.covered_fraction`): of a patch
        that dents the gel or of a near one (off the gel by ``-squeeze_mm``, at most
        :data:`letac.types.NEAR_GAP_MAX_MM`); 0 without a patch. Cheap (a coarse grid, no
        shading): the sensor profile darkens the view by it."""
        if patch is None or not (self.dents(patch) or self.near(patch)):
            return 0.0
        return self._gel.covered_fraction(patch, gap_mm)

    def dent_map_mm(self, patch: ContactPatch | None) -> NDArray[np.float32]:
        """How far the gel is pressed in at each output pixel (H, W), mm: the truth's
        ``depth_mm`` clipped at 0 (the pile-up ridge raised round a dent counts 0), without the
        rest of the truth; zeros without a contact that dents the gel."""
        out_h, out_w = self.config.height_px, self.config.width_px
        contact = self._touching_contact(patch)
        if contact is None:
            return np.zeros((out_h, out_w), dtype=np.float32)
        geometry = contact.geometry
        depth_w = np.maximum(geometry.phi * np.float32(contact.share), np.float32(0.0))
        depth = self._canvas_map(depth_w, *geometry.region)
        if self._resize_output:
            depth = np.asarray(
                cv2.resize(depth, (out_w, out_h), interpolation=cv2.INTER_AREA), dtype=np.float32
            )
        return depth

    @property
    def marker_grid_shape(self) -> tuple[int, int]:
        """(rows, cols) of the marker grid."""
        return self._marker_rows, self._marker_cols

    @property
    def marker_grid_origin_px(self) -> tuple[float, float, float, float]:
        """(x0, y0, pitch_x, pitch_y) of the marker grid without jitter, in output pixels: marker
        (r, c) rests at (x0 + c pitch_x, y0 + r pitch_y)."""
        return self._grid_origin_out

    # ------------------------------------------------------------------ frame assembly
    @staticmethod
    def dents(patch: ContactPatch | None) -> bool:
        """Whether ``patch`` presses the gel at all (a positive gel depth and approach)."""
        return patch is not None and patch.gel_depth_mm > 0.0 and patch.squeeze_mm > 0.0

    @staticmethod
    def near(patch: ContactPatch | None) -> bool:
        """Whether ``patch`` is a near one: an object off the gel by ``-squeeze_mm`` (0 to
        :data:`letac.types.NEAR_GAP_MAX_MM`), touching nothing (:class:`letac.types.ContactPatch`)."""
        return patch is not None and patch.gel_depth_mm <= 0.0 and -NEAR_GAP_MAX_MM <= patch.squeeze_mm <= 0.0

    def _touching_contact(self, patch: ContactPatch | None) -> GelContact | None:
        """The contact of a patch that dents the gel inside the view, else None."""
        if patch is None or not self.dents(patch):
            return None
        return self._gel.contact(patch)

    def _finish(
        self,
        canvas: NDArray[np.uint8],
        patch: ContactPatch | None,
        seq: int,
        time_s: float,
        disp: NDArray[np.float32],
        contact: GelContact | None,
        with_truth: bool,
    ) -> TactileFrame:
        """Add bank noise ``seq % N`` to the visible part of a clean canvas; attach the truth."""
        k = seq % self.config.noise_bank_size
        pad = self._pad
        view = canvas[pad : pad + self._height, pad : pad + self._width]
        image = cv2.add(view, self._noise_up[k])
        cv2.subtract(image, self._noise_down[k], dst=image)
        if self._resize_output:
            image = cv2.resize(
                image, (self.config.width_px, self.config.height_px), interpolation=cv2.INTER_AREA
            )
        truth: TactileTruth | None = None
        if with_truth:
            depth_full: NDArray[np.float32] | None = None
            mask_full: NDArray[np.bool_] | None = None
            if contact is not None:
                geometry = contact.geometry
                depth_w = geometry.phi * np.float32(contact.share)
                signed = np.float32(contact.approach_mm) - geometry.height
                depth_full, mask_full = self._truth_maps(depth_w, signed, *geometry.region)
            truth = self._make_truth(patch, self._marker_ref_int + disp, depth_full, mask_full)
        return TactileFrame(image=np.asarray(image, dtype=np.uint8), time_s=time_s, seq=seq, truth=truth)

    def _dot_targets(self, disp: NDArray[np.float32], region: tuple[int, int, int, int]) -> NDArray[np.int64]:
        """Where each dot is drawn (centres in eighths of a pixel, (K, 2)) for displacement
        ``disp``: displaced when it moved by more than 1/16 px or overlaps the shaded canvas
        ``region``, else at rest; when most dots are displaced, all are."""
        eighths = self._eighths(self._marker_ref_int + disp)
        overlapping, most_overlap = self._overlapping(region)
        if not most_overlap:
            displaced = (np.abs(disp) > np.float32(1.0 / 16.0)).any(axis=1)
            displaced |= overlapping
            if 2 * int(np.count_nonzero(displaced)) <= displaced.size:
                at_rest = ~displaced
                eighths[at_rest] = self._ref_eighths[at_rest]
        return eighths

    def _place_markers(
        self,
        canvases: _Canvases,
        disp: NDArray[np.float32],
        region: tuple[int, int, int, int],
        touched: tuple[int, int, int, int] | None,
    ) -> None:
        """Bring the dots of ``canvases.marked`` to their positions (:meth:`_dot_targets`) for
        displacement ``disp``. Redrawn: dots whose quantised position changed and dots
        overlapping ``touched`` (canvas pixels just replaced by the shaded gel). A dot whose
        anchor pixel stays is simply drawn over (every phase of the stamp covers the same
        pixels); one whose anchor moves is erased first.
        """
        if not self._draw_enabled:
            return
        eighths = self._dot_targets(disp, region)
        drawn = canvases.eighths
        redraw = (eighths != drawn).any(axis=1)
        if touched is not None:
            # dots drawn where the canvas was just replaced by the shaded gel
            tx0, tx1, ty0, ty1 = touched
            corner = (drawn >> _MARKER_PHASE_BITS) - self._pad
            half = self._stamp_half + 1
            ax, ay = corner[:, 0], corner[:, 1]
            redraw |= (ax + half >= tx0) & (ax - half < tx1) & (ay + half >= ty0) & (ay - half < ty1)
        count = int(np.count_nonzero(redraw))
        if count == 0:
            return
        dots = self._dots
        shift = dots.shift(eighths)
        squares = dots.squares_safe(canvases.shift, shift)
        shaded, marked = canvases.shaded, canvases.marked
        views = canvases.square_views
        new_anchor = ((eighths >> _MARKER_PHASE_BITS) != (drawn >> _MARKER_PHASE_BITS)).any(axis=1)
        moving = int(np.count_nonzero(new_anchor))
        if 2 * moving > new_anchor.size:
            # most dots move to other pixels: start over from the shaded gel and draw them all
            np.copyto(marked, shaded)
            dots.stamp(marked, shaded, eighths, squares=squares, views=views)
        else:
            if moving:  # erase them where they were
                dots.stamp(marked, shaded, drawn[new_anchor], squares=squares, erase=True, views=views)
            chosen = eighths if count == redraw.size else eighths[redraw]
            dots.stamp(marked, shaded, chosen, squares=squares, views=views)
        canvases.eighths = eighths
        canvases.shift = shift

    def _overlapping(self, region: tuple[int, int, int, int]) -> tuple[NDArray[np.bool_], bool]:
        """Markers whose dot at rest overlaps a canvas region (x0, x1, y0, y1), and whether that
        is most of them (then every dot is drawn displaced); cached per region."""
        if region != self._overlap_key:
            x0, x1, y0, y1 = region
            right, left, bottom, top = self._ref_reach
            mask = (right >= x0) & (left < x1) & (bottom >= y0) & (top < y1)
            self._overlap_mask = (mask, 2 * int(np.count_nonzero(mask)) > mask.size)
            self._overlap_key = region
        return self._overlap_mask

    # ------------------------------------------------------------------ optics
    def _slope_maps(
        self, geometry: GelGeometry, share: float
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Shading-table coordinates (x, y) of the gel surface slopes for depth share x phi.

        Slope of z = -d: -(d[x+1] - d[x-1]) / (2 p), mapped into table coordinates c + s x slope.
        """
        k = -self._lut_scale * share / (2.0 * self._work_pitch_mm)
        phi = geometry.phi
        map_x = cv2.Sobel(phi, cv2.CV_32F, 1, 0, ksize=1, scale=k, delta=self._lut_centre)
        map_y = cv2.Sobel(phi, cv2.CV_32F, 0, 1, ksize=1, scale=k, delta=self._lut_centre)
        return np.asarray(map_x, dtype=np.float32), np.asarray(map_y, dtype=np.float32)

    def _shading(
        self,
        geometry: GelGeometry,
        share: float,
        maps: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
    ) -> NDArray[np.float32]:
        """Colour change (DN, float, the canvas region's shape x 3) of the dented gel, from the
        slope maps (computed for ``share`` when not given)."""
        if maps is None:
            maps = self._slope_maps(geometry, share)
        x0, x1, y0, y1 = geometry.region
        delta_rgbx = cv2.remap(self._lut, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        delta_rgb = cv2.cvtColor(delta_rgbx, cv2.COLOR_RGBA2RGB)
        ds = self._ds
        if ds > 1:
            bh, bw = geometry.phi.shape
            delta_rgb = cv2.resize(delta_rgb, (bw * ds, bh * ds), interpolation=cv2.INTER_LINEAR)
            delta_rgb = delta_rgb[: y1 - y0, : x1 - x0]
        return np.asarray(delta_rgb, dtype=np.float32)

    def _shade_into(
        self,
        canvases: _Canvases,
        geometry: GelGeometry,
        maps: tuple[NDArray[np.float32], NDArray[np.float32]],
    ) -> tuple[int, int, int, int]:
        """Shade the geometry's region of both canvases from the slope maps (the previous region
        reverts to the plain gel); returns the canvas box the change covers (dots there need
        redrawing)."""
        region = geometry.region
        x0, x1, y0, y1 = region
        pad = self._pad
        base = self._clean_base
        shaded, marked = canvases.shaded, canvases.marked
        old = canvases.region
        if old is not None:
            # the part of the old region the new one does not cover reverts to the plain gel
            for rx0, rx1, ry0, ry1 in _box_minus(old, region):
                was = (slice(pad + ry0, pad + ry1), slice(pad + rx0, pad + rx1))
                shaded[was] = base[was]
                marked[was] = base[was]
        view = (slice(pad + y0, pad + y1), slice(pad + x0, pad + x1))
        shading = self._shading(geometry, 0.0, maps)
        cv2.add(self._clean_base_f32[view], shading, dst=shaded[view], dtype=cv2.CV_8U)
        marked[view] = shaded[view]
        canvases.region = region
        if old is None:
            return region
        return min(x0, old[0]), max(x1, old[1]), min(y0, old[2]), max(y1, old[3])

    # ------------------------------------------------------------------ truth
    def _canvas_map(
        self, values_w: NDArray[np.float32], x0: int, x1: int, y0: int, y1: int
    ) -> NDArray[np.float32]:
        """An optics-grid map of a canvas region at the internal canvas's resolution (zeros
        outside the region)."""
        ds = self._ds
        full = np.zeros((self._height, self._width), dtype=np.float32)
        if ds > 1:
            bh, bw = values_w.shape
            full[y0:y1, x0:x1] = cv2.resize(values_w, (bw * ds, bh * ds), interpolation=cv2.INTER_LINEAR)[
                : y1 - y0, : x1 - x0
            ]
        else:
            full[y0:y1, x0:x1] = values_w
        return full

    def _truth_maps(
        self, depth_w: NDArray[np.float32], signed_w: NDArray[np.float32], x0: int, x1: int, y0: int, y1: int
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """Full-resolution depth (mm) and contact mask on the internal canvas."""
        depth = self._canvas_map(depth_w, x0, x1, y0, y1)
        mask = self._canvas_map(signed_w, x0, x1, y0, y1) > 0.0
        return depth, mask

    def _make_truth(
        self,
        patch: ContactPatch | None,
        marker_int: NDArray[np.float32],
        depth_full: NDArray[np.float32] | None,
        mask_full: NDArray[np.bool_] | None,
    ) -> TactileTruth:
        cfg = self.config
        out_h, out_w = cfg.height_px, cfg.width_px
        if depth_full is None or mask_full is None:
            depth = np.zeros((out_h, out_w), dtype=np.float32)
            mask = np.zeros((out_h, out_w), dtype=np.bool_)
        elif self._resize_output:
            depth = np.asarray(
                cv2.resize(depth_full, (out_w, out_h), interpolation=cv2.INTER_AREA), dtype=np.float32
            )
            mask = (
                cv2.resize(mask_full.astype(np.float32), (out_w, out_h), interpolation=cv2.INTER_AREA) > 0.5
            )
        else:
            depth, mask = depth_full, mask_full
        marker_px = marker_int.copy()
        marker_px[:, 0] = (marker_px[:, 0] + 0.5) * self._out_scale_x - 0.5
        marker_px[:, 1] = (marker_px[:, 1] + 0.5) * self._out_scale_y - 0.5
        visible = (
            (marker_px[:, 0] >= 0.0)
            & (marker_px[:, 0] <= out_w - 1)
            & (marker_px[:, 1] >= 0.0)
            & (marker_px[:, 1] <= out_h - 1)
        )
        normal = patch.normal_force_n if patch is not None else 0.0
        shear_force = patch.shear_force_n if patch is not None else (0.0, 0.0)
        return TactileTruth(
            contact_mask=mask,
            depth_mm=depth,
            marker_ref_px=self.marker_ref_px,
            marker_px=marker_px,
            marker_visible=visible,
            normal_force_n=float(normal),
            shear_force_n=(float(shear_force[0]), float(shear_force[1])),
        )


def _box_minus(
    box: tuple[int, int, int, int], cut: tuple[int, int, int, int]
) -> list[tuple[int, int, int, int]]:
    """Disjoint boxes (x0, x1, y0, y1), half-open, covering ``box`` minus ``cut``: the bands
    above and below ``cut``, then the parts left and right of it between them."""
    x0, x1, y0, y1 = box
    cx0, cx1, cy0, cy1 = cut
    if cx0 >= x1 or cx1 <= x0 or cy0 >= y1 or cy1 <= y0:
        return [box] if x0 < x1 and y0 < y1 else []
    parts = []
    if y0 < cy0:
        parts.append((x0, x1, y0, cy0))
    if cy1 < y1:
        parts.append((x0, x1, cy1, y1))
    my0, my1 = max(y0, cy0), min(y1, cy1)
    if x0 < cx0:
        parts.append((x0, cx0, my0, my1))
    if cx1 < x1:
        parts.append((cx1, x1, my0, my1))
    return parts
