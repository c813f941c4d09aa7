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

:class:`letac.tactile.render.stream.GelSightStream` renders frame sequences incrementally on
the same tables (within one grey level of :meth:`GelSightRenderer.render`).

Symbol table (paper / DESIGN symbol -> code name -> unit):

=================  ===========================  ==========================================
symbol             code name                    unit
=================  ===========================  ==========================================
delta              ``squeeze_mm``               mm, total approach of object and gel
d_g                ``gel_depth_mm``             mm, deepest gel indentation
kappa              ``conformity``               -, 0 rigid .. 1 softer than the gel
d(x, y)            ``depth_mm``                 mm, gel indentation (truth)
sigma_s            ``skirt_sigma_mm``           mm
u_t                ``shear_mm``                 mm, tangential displacement of the stick zone
c / a              ``stick_ratio``              -, stick radius over contact radius
L_t                ``shear_decay_mm``           mm
q                  ``slip_rim_fraction``        -, rim displacement / stick displacement at gross slip
beta               ``bulge_gain_mm``            mm
sigma_b            ``bulge_sigma_mm``           mm
p                  ``mm_per_px``                mm per output pixel (x; ``mm_per_px_y`` for y)
d_g / delta        ``share``                    -, the gel's share of the approach
phi                ``_Geometry.phi``            mm, gel surface depth at unit share
=================  ===========================  ==========================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.tactile.render.config import RenderConfig
from letac.tactile.render.dots import DotStamper
from letac.tactile.render.optics import (
    LUT_SIZE,
    LUT_SLOPE_RANGE,
    background_image,
    marker_stamp_table,
    shading_lut,
)
from letac.tactile.render.shapes import footprint_half_extent_mm, surface_height_mm, texture_patch_mm
from letac.types import ContactPatch, SurfaceKind, TactileFrame, TactileTruth

__all__ = ["GelSightRenderer"]

_MARKER_PHASE_BITS = 3
_MARKER_PHASES = 1 << _MARKER_PHASE_BITS
#: Target pitch of the marker-field grid (shear, partial slip, bulge), mm.
_FIELD_PITCH_MM = 0.25
#: Resolution of the approach (relative, log steps of 0.5 %: within +-0.25 %) and of the
#: conformity for the gel geometry: patches closer than that share it (scaled by their own
#: depth share), so a held, slowly relaxing grasp reuses it frame after frame.
_APPROACH_STEP = 0.005
_CONFORMITY_STEP = 1e-3


@dataclass(frozen=True)
class _Box:
    """Half-open pixel box [x0, x1) x [y0, y1) on the optics grid."""

    x0: int
    x1: int
    y0: int
    y1: int


#: (inside, exp(-outside distance / L_t), inside distance, largest inside distance) at the
#: marker corner cells of the marker-field grid.
_ShearData = tuple[NDArray[np.bool_], NDArray[np.float32], NDArray[np.float32], float]


@dataclass(eq=False)
class _Geometry:
    """The gel's response to one contact pose, optics box and resolved approach, at unit depth
    share: ``phi`` (mm) on the optics ``box`` (canvas ``region``), the depth being share x phi;
    the surface ``height`` (mm) on the box; ``bulge_unit`` the markers' bulge displacement at
    unit share (mm, (K, 2)); ``inside_cells`` the contact cells of the marker-field grid from
    ``shear_origin``, and from them the contact data of the shear field at the markers (None: no
    contact cell), made once asked for (:meth:`GelSightRenderer._shear_data`: a grasp without
    shear, like a hand-over, never needs it). ``sobel_max``: the largest central differences of
    phi along x and y (mm), once asked for."""

    box: _Box
    region: tuple[int, int, int, int]
    approach_mm: float
    phi: NDArray[np.float32]
    height: NDArray[np.float32]
    bulge_unit: NDArray[np.float32] | None
    inside_cells: NDArray[np.bool_]
    shear_origin: tuple[int, int]
    shear_data: _ShearData | None = None
    shear_done: bool = False
    sobel_max: tuple[float, float] | None = None


@dataclass(frozen=True, eq=False)
class _Contact:
    """One frame's contact: its ``geometry``, the exact ``approach_mm`` and the gel's depth
    ``share`` (depth = share x phi)."""

    geometry: _Geometry
    approach_mm: float
    share: float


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
        lut3 = shading_lut(cfg.light_gain, cfg.light_rotation_deg)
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
        # marker centres on the marker-field grid (cell j = optics pixel stride x j), as remap maps
        work_x = (self._marker_ref_int[:, 0] - (ds - 1) / 2.0) / ds
        work_y = (self._marker_ref_int[:, 1] - (ds - 1) / 2.0) / ds
        self._marker_field_x = np.ascontiguousarray((work_x / st).reshape(1, -1), dtype=np.float32)
        self._marker_field_y = np.ascontiguousarray((work_y / st).reshape(1, -1), dtype=np.float32)
        self._init_marker_sampling()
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
        # Caches (pure functions of their keys, so results do not depend on what was rendered
        # before). A grasp keeps its pose for many frames: pose (surface, centre, slip) and
        # optics box -> surface height; pose, box, resolved approach and conformity -> gel
        # geometry.
        self._height_cache: dict[tuple[Any, ...], NDArray[np.float32]] = {}
        self._height_box: dict[tuple[Any, ...], _Box] = {}  # untextured pose -> box seen first
        self._geometry_cache: dict[tuple[Any, ...], _Geometry] = {}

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

    # ------------------------------------------------------------------ static helpers
    def _init_marker_sampling(self) -> None:
        """Bilinear sampling of the marker-field grid at the reference marker centres.

        The same arithmetic as ``cv2.remap`` (INTER_LINEAR, BORDER_REPLICATE, exact float
        weights in OpenCV 5): four corner cells clamped to the grid. For every corner also its x
        and y neighbours with OpenCV's default reflect-101 border, so that a central-difference
        derivative (``cv2.Sobel`` ksize 1) can be evaluated at the corners only. Fields are then
        evaluated at 4 K cells instead of the whole grid.
        """
        fh, fw = self._field_h, self._field_w
        fx = self._marker_field_x[0]
        fy = self._marker_field_y[0]
        x0 = np.floor(fx).astype(np.int64)
        y0 = np.floor(fy).astype(np.int64)
        ax = (fx - np.floor(fx)).astype(np.float32)
        ay = (fy - np.floor(fy)).astype(np.float32)
        cx = np.stack([x0, x0 + 1, x0, x0 + 1], axis=1).clip(0, fw - 1)  # (K, 4)
        cy = np.stack([y0, y0, y0 + 1, y0 + 1], axis=1).clip(0, fh - 1)
        one = np.float32(1.0)
        self._corner_weights = np.stack(
            [(one - ay) * (one - ax), (one - ay) * ax, ay * (one - ax), ay * ax], axis=1
        ).astype(np.float32)
        self._corner_index = cy * fw + cx

        def reflect101(i: NDArray[np.int64], n: int) -> NDArray[np.int64]:
            if n == 1:
                return np.zeros_like(i)
            i = np.abs(i)
            return np.where(i >= n, 2 * n - 2 - i, i)

        self._corner_grad_index = np.stack(
            [
                cy * fw + reflect101(cx + 1, fw),
                cy * fw + reflect101(cx - 1, fw),
                reflect101(cy + 1, fh) * fw + cx,
                reflect101(cy - 1, fh) * fw + cx,
            ],
            axis=1,
        )  # (K, 4 neighbours, 4 corners)
        self._field_pitch_mm = self._field_stride * self._work_pitch_mm
        self._shear_decay_per_cell = np.float32(-self._field_pitch_mm / self.config.shear_decay_mm)
        self._bulge_sigma_cells = self.config.bulge_sigma_mm / self._field_pitch_mm
        self._bulge_scale = np.float32(-self.config.bulge_gain_mm / (2.0 * self._field_pitch_mm))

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
        disp = self._marker_displacement_px(patch, contact)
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
        disp = self._marker_displacement_px(patch, contact).copy()
        disp[:, 0] *= np.float32(self._out_scale_x)
        disp[:, 1] *= np.float32(self._out_scale_y)
        return disp.reshape(rows, cols, 2)

    def depth_preview_mm(self, patch: ContactPatch | None, step_px: int = 4) -> NDArray[np.float32]:
        """The gel's indentation depth (mm), on a grid ``step_px`` times coarser than the internal
        canvas (shape ``(ceil(h / step), ceil(w / step))``): a cheap, truth-free view of where and
        how deep the gel is pressed (the sensor profile darkens the pressed coating by it)."""
        h, w = self._height, self._width
        out = np.zeros((-(-h // step_px), -(-w // step_px)), dtype=np.float32)
        contact = self._touching_contact(patch)
        if contact is None:
            return out
        x0, x1, y0, y1 = contact.geometry.region
        gx0, gy0 = x0 // step_px, y0 // step_px
        gw, gh = max(-(-(x1 - x0) // step_px), 1), max(-(-(y1 - y0) // step_px), 1)
        phi_small = cv2.resize(contact.geometry.phi, (gw, gh), interpolation=cv2.INTER_AREA)
        small = np.asarray(phi_small, dtype=np.float32) * np.float32(contact.share)
        gw, gh = min(gw, out.shape[1] - gx0), min(gh, out.shape[0] - gy0)
        if gw > 0 and gh > 0:
            out[gy0 : gy0 + gh, gx0 : gx0 + gw] = small[:gh, :gw]
        return out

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

    def _touching_contact(self, patch: ContactPatch | None) -> _Contact | None:
        """The contact of a patch that dents the gel inside the view, else None."""
        if patch is None or not self.dents(patch):
            return None
        return self._contact(patch)

    def _finish(
        self,
        canvas: NDArray[np.uint8],
        patch: ContactPatch | None,
        seq: int,
        time_s: float,
        disp: NDArray[np.float32],
        contact: _Contact | None,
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

    # ------------------------------------------------------------------ contact geometry
    def _contact_box(self, patch: ContactPatch, approach_mm: float, sigma_mm: float) -> _Box | None:
        """Optics-grid box covering the contact and its skirt, clipped to the image; None if outside."""
        ext_x, ext_y = footprint_half_extent_mm(patch.surface, approach_mm)
        if math.isfinite(patch.gel_dome_radius_mm):
            # the dome's sag alone closes the gap beyond sqrt(2 R_d approach) (texture peaks aside)
            depth = approach_mm + 3.0 * patch.surface.texture_amplitude_mm
            reach = math.sqrt(2.0 * patch.gel_dome_radius_mm * depth)
            ext_x, ext_y = min(ext_x, reach), min(ext_y, reach)
        margin = 3.0 * sigma_mm + 2.0 * self._work_pitch_mm
        cx, cy = patch.center_mm
        wp = self._work_pitch_mm
        x_first = float(self._work_x_mm[0])
        y_first = float(self._work_y_mm[0])
        x0 = math.floor((cx - ext_x - margin - x_first) / wp)
        x1 = math.ceil((cx + ext_x + margin - x_first) / wp) + 1
        y0 = math.floor((cy - ext_y - margin - y_first) / wp)
        y1 = math.ceil((cy + ext_y + margin - y_first) / wp) + 1
        x0, x1 = max(x0, 0), min(x1, self._work_w)
        y0, y1 = max(y0, 0), min(y1, self._work_h)
        if x1 - x0 < 2 or y1 - y0 < 2:
            return None
        return _Box(x0, x1, y0, y1)

    def _canvas_region(self, box: _Box) -> tuple[int, int, int, int]:
        """Internal-canvas pixel range (x0, x1, y0, y1), unpadded, covered by an optics box."""
        ds = self._ds
        return box.x0 * ds, min(box.x1 * ds, self._width), box.y0 * ds, min(box.y1 * ds, self._height)

    def _surface_height(self, patch: ContactPatch, box: _Box) -> NDArray[np.float32]:
        """Object surface height h (mm, texture included) on the optics-grid box, cached per pose.

        An untextured pose seen with a second box (a contact growing while the gripper closes)
        gets its height over the whole optics grid, of which every later box is a slice (the
        same values: the height is evaluated point by point).
        """
        surface = patch.surface
        cx, cy = patch.center_mm
        dome = patch.gel_dome_radius_mm
        if surface.texture_amplitude_mm > 0.0:
            key: tuple[Any, ...] = (surface, cx, cy, dome, patch.slip_mm, box)
        else:
            pose = (surface, cx, cy, dome, None)
            whole = self._height_cache.get(pose)
            if whole is None and self._height_box.get(pose, box) != box:
                whole = self._height_on(patch, _Box(0, self._work_w, 0, self._work_h))
                self._remember_height(pose, whole)
            if whole is not None:
                return whole[box.y0 : box.y1, box.x0 : box.x1]
            self._height_box[pose] = box
            key = (surface, cx, cy, dome, box)
        cached = self._height_cache.get(key)
        if cached is None:
            cached = self._height_on(patch, box)
            self._remember_height(key, cached)
        return cached

    def _remember_height(self, key: tuple[Any, ...], height: NDArray[np.float32]) -> None:
        if len(self._height_cache) >= 8:
            self._height_cache.clear()
            self._height_box.clear()
        self._height_cache[key] = height

    def _height_on(self, patch: ContactPatch, box: _Box) -> NDArray[np.float32]:
        """The surface height (mm) evaluated on an optics-grid box (read-only array)."""
        surface = patch.surface
        cx, cy = patch.center_mm
        xs = self._work_x_mm[box.x0 : box.x1] - np.float32(cx)
        ys = self._work_y_mm[box.y0 : box.y1] - np.float32(cy)
        theta = math.radians(surface.axis_deg)
        cos_t, sin_t = math.cos(theta), math.sin(theta)
        if surface.kind is SurfaceKind.SPHERE:
            u: NDArray[np.float32] = xs[None, :]
            v: NDArray[np.float32] = ys[:, None]
        else:
            u = xs[None, :] * np.float32(cos_t) + ys[:, None] * np.float32(sin_t)
            v = ys[:, None] * np.float32(cos_t) - xs[None, :] * np.float32(sin_t)
        height = surface_height_mm(surface, u, v)
        dome_r = patch.gel_dome_radius_mm
        if math.isfinite(dome_r):
            # a domed pad: the gap grows by the dome's sag r^2 / (2 R_d) about the contact point
            sag = (xs[None, :] * xs[None, :] + ys[:, None] * ys[:, None]) * np.float32(0.5 / dome_r)
            height = height + sag
        if surface.texture_amplitude_mm > 0.0:
            sx, sy = patch.slip_mm
            origin = (float(xs[0]) - sx, float(ys[0]) - sy)
            height = height + texture_patch_mm(surface, self._work_pitch_mm, origin, (ys.size, xs.size))
        height = np.ascontiguousarray(height, dtype=np.float32)
        height.setflags(write=False)
        return height

    def _contact(self, patch: ContactPatch) -> _Contact | None:
        """The patch's contact on the gel this frame, None when it misses the view.

        The gel geometry (draped depth shape phi, the contact mask and distances of the shear
        field, the marker bulge) is cached per pose, optics box and approach resolved to
        ``_APPROACH_STEP`` (relative) and conformity to ``_CONFORMITY_STEP``, so a held grasp
        reuses it frame after frame; the depth is share x phi with the exact gel depth, and the
        truth's contact mask uses the exact approach.
        """
        cfg = self.config
        approach = max(patch.squeeze_mm, patch.gel_depth_mm)
        level = round(math.log(approach) / _APPROACH_STEP)
        kappa_level = round(min(max(patch.conformity, 0.0), 1.0) / _CONFORMITY_STEP)
        kappa = kappa_level * _CONFORMITY_STEP
        sigma_mm = cfg.skirt_sigma_mm * (1.0 + cfg.skirt_conformity_gain * kappa)
        box = self._contact_box(patch, math.exp(level * _APPROACH_STEP), sigma_mm)
        if box is None:
            return None
        surface = patch.surface
        cx, cy = patch.center_mm
        slip = patch.slip_mm if surface.texture_amplitude_mm > 0.0 else None
        key = (surface, cx, cy, patch.gel_dome_radius_mm, slip, box, level, kappa_level)
        geometry = self._geometry_cache.get(key)
        if geometry is None:
            geometry = self._geometry(patch, box, math.exp(level * _APPROACH_STEP), sigma_mm, kappa)
            if len(self._geometry_cache) >= 8:
                self._geometry_cache.clear()
            self._geometry_cache[key] = geometry
        return _Contact(
            geometry=geometry, approach_mm=approach, share=patch.gel_depth_mm / geometry.approach_mm
        )

    def _geometry(
        self, patch: ContactPatch, box: _Box, approach_mm: float, sigma_mm: float, kappa: float
    ) -> _Geometry:
        """Draped gel depth per unit share for a pose, box and (resolved) approach."""
        height = self._surface_height(patch, box)
        dent = np.maximum(np.float32(approach_mm) - height, np.float32(0.0))
        phi = self._drape(dent, sigma_mm / self._work_pitch_mm, kappa)
        phi.setflags(write=False)
        st = self._field_stride
        ex0, ey0 = -(-box.x0 // st) * st, -(-box.y0 // st) * st
        cells = (slice(ey0 - box.y0, None, st), slice(ex0 - box.x0, None, st))
        origin = (ey0 // st, ex0 // st)
        return _Geometry(
            box=box,
            region=self._canvas_region(box),
            approach_mm=approach_mm,
            phi=phi,
            height=height,
            bulge_unit=self._bulge_at_markers(phi[cells], origin),
            inside_cells=height[cells] < np.float32(approach_mm),
            shear_origin=origin,
        )

    def _shear_data(self, geometry: _Geometry) -> _ShearData | None:
        """The geometry's shear-field contact data (:meth:`_mask_distances`), computed once."""
        if not geometry.shear_done:
            geometry.shear_data = self._mask_distances(geometry.inside_cells, geometry.shear_origin)
            geometry.shear_done = True
        return geometry.shear_data

    def _drape(self, dent: NDArray[np.float32], sigma_px: float, kappa: float) -> NDArray[np.float32]:
        """Gel surface from the object's imprint ``dent`` (mm, on the optics box): the skirt
        (low-pass, contact re-imposed, rim blended by the conformity) and the pile-up ridge."""
        cfg = self.config
        depth = dent
        if sigma_px > 0.05:
            wide: NDArray[np.float32] | None = None
            if cfg.pileup_gain > 0.0 and sigma_px > 3.0:
                skirt, wide = self._blur_pair(depth, sigma_px, sigma_px * cfg.pileup_sigma_ratio)
            else:
                skirt = self._blur(depth, sigma_px)
                if cfg.pileup_gain > 0.0:
                    wide = self._blur(depth, sigma_px * cfg.pileup_sigma_ratio)
            kappa32 = np.float32(kappa)
            draped = np.maximum(depth, skirt)
            if kappa > 0.0:
                draped += kappa32 * (skirt - draped)
            if wide is not None:
                # incompressible gel: displaced volume rises in a low ridge around the dent
                ridge = np.maximum(wide - draped, np.float32(0.0))
                draped -= np.float32(cfg.pileup_gain) * ridge
            depth = draped
        return np.ascontiguousarray(depth, dtype=np.float32)

    @staticmethod
    def _blur(img: NDArray[Any], sigma_px: float) -> NDArray[np.float32]:
        """Gaussian blur; wide kernels run on a decimated copy (same result to the eye, faster)."""
        if sigma_px <= 3.0:
            return np.asarray(cv2.GaussianBlur(img, (0, 0), sigma_px, borderType=cv2.BORDER_REPLICATE))
        factor = int(sigma_px // 1.5)
        h, w = img.shape
        small_w, small_h = max(w // factor, 1), max(h // factor, 1)
        small = cv2.resize(img, (small_w, small_h), interpolation=cv2.INTER_AREA)
        sx = sigma_px * small_w / w
        sy = sigma_px * small_h / h
        small = cv2.GaussianBlur(small, (0, 0), sigmaX=sx, sigmaY=sy, borderType=cv2.BORDER_REPLICATE)
        return np.asarray(cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR))

    @staticmethod
    def _blur_pair(
        img: NDArray[Any], sigma_px: float, wide_sigma_px: float
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Two Gaussian blurs (sigma_px > 3) from one decimated copy."""
        factor = int(sigma_px // 1.5)
        h, w = img.shape
        small_w, small_h = max(w // factor, 1), max(h // factor, 1)
        small = cv2.resize(img, (small_w, small_h), interpolation=cv2.INTER_AREA)
        out = []
        for sigma in (sigma_px, wide_sigma_px):
            blurred = cv2.GaussianBlur(
                small,
                (0, 0),
                sigmaX=sigma * small_w / w,
                sigmaY=sigma * small_h / h,
                borderType=cv2.BORDER_REPLICATE,
            )
            out.append(
                np.asarray(cv2.resize(blurred, (w, h), interpolation=cv2.INTER_LINEAR), dtype=np.float32)
            )
        return out[0], out[1]

    # ------------------------------------------------------------------ optics
    def _slope_maps(
        self, geometry: _Geometry, share: float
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
        geometry: _Geometry,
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
        geometry: _Geometry,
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

    # ------------------------------------------------------------------ markers
    def _bulge_at_markers(
        self, phi_cells: NDArray[np.float32], origin: tuple[int, int]
    ) -> NDArray[np.float32] | None:
        """Bulge displacement (K, 2) in mm at unit depth share: u_b = -beta grad(G * d) on the
        marker-field grid (``phi_cells``: the depth on its cells from ``origin``), at the markers."""
        if self.config.bulge_gain_mm <= 0.0:
            return None
        jy, jx = origin
        sh, sw = phi_cells.shape
        depth_f = np.zeros((self._field_h, self._field_w), dtype=np.float32)
        depth_f[jy : jy + sh, jx : jx + sw] = phi_cells
        smooth = cv2.GaussianBlur(depth_f, (0, 0), self._bulge_sigma_cells, borderType=cv2.BORDER_REPLICATE)
        # central differences at the corner cells: [x+1, x-1, y+1, y-1] x 4 corners
        near = smooth.take(self._corner_grad_index)  # (K, 4, 4)
        grad = np.empty((near.shape[0], 2, 4), dtype=np.float32)
        np.subtract(near[:, 0], near[:, 1], out=grad[:, 0])
        np.subtract(near[:, 2], near[:, 3], out=grad[:, 1])
        grad *= self._bulge_scale
        grad *= self._corner_weights[:, None, :]
        bulge = np.ascontiguousarray(grad.sum(axis=2), dtype=np.float32)
        bulge.setflags(write=False)
        return bulge

    def _marker_displacement_px(self, patch: ContactPatch, contact: _Contact) -> NDArray[np.float32]:
        """Marker displacement (K, 2) in internal pixels: shear (with partial slip) and bulge."""
        sx, sy = patch.shear_mm
        disp_mm: NDArray[np.float32] | None = None
        shear_data = self._shear_data(contact.geometry) if (sx != 0.0 or sy != 0.0) else None
        if shear_data is not None:
            factor = self._shear_factor_at_markers(shear_data, patch.stick_ratio)
            disp_mm = factor[:, None] * np.array([sx, sy], dtype=np.float32)
        bulge_unit = contact.geometry.bulge_unit
        if bulge_unit is not None:
            bulge = bulge_unit * np.float32(contact.share)
            disp_mm = bulge if disp_mm is None else disp_mm + bulge
        if disp_mm is None:
            return self._zero_disp
        disp_mm *= np.float32(1.0 / self._pitch_mm)
        return disp_mm

    def _shear_factor_at_markers(self, shear_data: _ShearData, stick_ratio: float) -> NDArray[np.float32]:
        """Fraction (K,) of the stick-zone shear displacement the gel carries at each marker.

        Stick zone (distance from the rim >= (1 - c/a) x the largest such distance): 1. Slip
        annulus: rises smoothly from the rim value q' = 1 - (1 - q) sqrt(1 - c/a) to 1. Outside:
        q' exp(-distance / L_t). Evaluated at the four cells around each marker and combined
        bilinearly.
        """
        inside, outside_decay, d_in, d_in_max = shear_data
        stick = min(max(stick_ratio, 0.0), 1.0)
        rim = 1.0 - (1.0 - self.config.slip_rim_fraction) * math.sqrt(1.0 - stick)
        field = outside_decay * np.float32(rim)
        if stick < 1.0:
            t = d_in * np.float32(1.0 / max((1.0 - stick) * d_in_max, 1e-6))
            np.minimum(t, np.float32(1.0), out=t)
            # rim + (1 - rim) t^2 (3 - 2 t), evaluated in place (the same float32 operations)
            ramp = np.multiply(t, t)
            cubic = np.multiply(t, np.float32(2.0))
            np.subtract(np.float32(3.0), cubic, out=cubic)
            ramp *= cubic
            ramp *= np.float32(1.0 - rim)
            ramp += np.float32(rim)
            np.copyto(field, ramp, where=inside)
        else:
            field[inside] = np.float32(1.0)
        return np.einsum("kc,kc->k", field, self._corner_weights)

    def _mask_distances(self, inside_cells: NDArray[np.bool_], origin: tuple[int, int]) -> _ShearData | None:
        """Contact mask on the marker-field grid (``inside_cells`` from ``origin``) reduced to
        what the shear field needs at the marker corners: inside or not, exp(-outside distance /
        L_t) and the inside distance (cells); plus the largest inside distance. None if empty."""
        jy, jx = origin
        sh, sw = inside_cells.shape
        mask = np.zeros((self._field_h, self._field_w), dtype=np.uint8)
        mask[jy : jy + sh, jx : jx + sw] = inside_cells
        index = self._corner_index
        d_in = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
        d_in_max = float(d_in.max())
        if d_in_max <= 0.0:
            return None
        d_out = cv2.distanceTransform(1 - mask, cv2.DIST_L2, 3).take(index)
        d_out -= np.float32(0.5)
        np.maximum(d_out, np.float32(0.0), out=d_out)
        d_out *= self._shear_decay_per_cell
        return mask.take(index) > 0, np.exp(d_out), d_in.take(index), d_in_max

    # ------------------------------------------------------------------ truth
    def _truth_maps(
        self, depth_w: NDArray[np.float32], signed_w: NDArray[np.float32], x0: int, x1: int, y0: int, y1: int
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """Full-resolution depth (mm) and contact mask on the internal canvas."""
        ds = self._ds
        depth = np.zeros((self._height, self._width), dtype=np.float32)
        mask = np.zeros((self._height, self._width), dtype=np.bool_)
        if ds > 1:
            bh, bw = depth_w.shape
            up_depth = cv2.resize(depth_w, (bw * ds, bh * ds), interpolation=cv2.INTER_LINEAR)[
                : y1 - y0, : x1 - x0
            ]
            up_signed = cv2.resize(signed_w, (bw * ds, bh * ds), interpolation=cv2.INTER_LINEAR)[
                : y1 - y0, : x1 - x0
            ]
        else:
            up_depth, up_signed = depth_w, signed_w
        depth[y0:y1, x0:x1] = up_depth
        mask[y0:y1, x0:x1] = up_signed > 0.0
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
