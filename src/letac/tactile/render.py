"""Fast GelSight-type tactile image renderer with ground truth (DESIGN.md section 6).

Pipeline per frame (all static parts precomputed in :class:`GelSightRenderer`):

1. Indentation: the object surface height h (``render_shapes``) over a bounding box of the
   contact; gel and object act as springs in series, so the gel takes the share
   ``gel_depth / squeeze`` of the local approach: d = (d_g / delta) * max(delta - h, 0).
   A soft object (high conformity) therefore leaves a wide, shallow dent.
2. Gel skirt: the gel is a continuum, so around the contact it drapes; d_s = G_sigma * d with the
   contact re-imposed (d_f = max(d, d_s)); for conforming objects the rim itself is softened
   (d_f blends towards d_s by the conformity) and sigma grows with conformity.
3. Shading: slopes of z = -d_f through a three-light table (``render_optics.shading_lut``), added
   to the pre-drawn background. The optics run on a grid ``optics_downsample`` times coarser than
   the image and are upsampled (the real sensor's optics are blurrier than that).
4. Markers: the gel surface moves tangentially by the shear (uniform in the stick zone, lagging in
   the Cattaneo-Mindlin slip annulus, decaying outside the contact over ``shear_decay_mm``) and
   radially by the bulge of squeezed, incompressible gel (u_b = -beta grad(G * d_f)). Both fields
   are evaluated at the marker centres only and the markers are stamped as dots.
5. Noise: a pre-drawn bank of noisy background frames, indexed by ``seq`` (deterministic).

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
=================  ===========================  ==========================================
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.tactile.render_optics import (
    LUT_SIZE,
    LUT_SLOPE_RANGE,
    background_image,
    marker_stamp_table,
    shading_lut,
)
from letac.tactile.render_shapes import footprint_half_extent_mm, surface_height_mm, texture_patch_mm
from letac.types import ContactPatch, SurfaceKind, SurfaceSpec, TactileFrame, TactileTruth

__all__ = [
    "GelSightRenderer",
    "RenderConfig",
    "benchmark_patches",
    "benchmark_render_fps",
]

_RGB = tuple[float, float, float]
_MARKER_PHASES = 8
#: Target pitch of the marker-field grid (shear, partial slip, bulge), mm.
_FIELD_PITCH_MM = 0.25


def _finite(value: float) -> bool:
    return math.isfinite(value)


@dataclass(frozen=True)
class RenderConfig:
    """Everything the simulated GelSight image depends on (all fields can be domain-randomised).

    Geometry: ``height_px`` x ``width_px`` output image at ``mm_per_px`` per pixel along x and
    ``mm_per_px_y`` along y (``None``: square pixels). The default is a GelSight Mini after its
    15 % crop: 240 x 320 at 0.063 mm/px. :meth:`letac_dataset_224` gives the authors' 224 x 224
    portrait frames (the same gel area squeezed to a square).

    Markers: a square grid of pitch ``marker_pitch_mm`` centred on the pad (shifted by
    ``marker_offset_px``, each dot displaced by a fabrication jitter of RMS ``marker_jitter_mm``
    drawn from ``marker_seed``), dots of radius ``marker_radius_mm`` blended towards
    ``marker_rgb`` by ``marker_darkness`` at their core.

    Lighting: ``background_rgb`` times ``background_gain`` at the pad centre, vignetting,
    coloured tints along the sides (``edge_tints_rgb``: left, top, right, bottom), a fixed blotchy
    gel pattern of RMS ``background_texture_dn`` (drawn from ``noise_seed``), shading
    contrast ``light_gain``; ``light_rotation_deg`` turns the light ring.

    Noise: Gaussian, ``noise_std`` DN, ``noise_bank_size`` frames pre-drawn from ``noise_seed``.

    Gel mechanics as seen by the optics: ``skirt_sigma_mm`` (+ ``skirt_conformity_gain`` times
    conformity, relative), ``pileup_gain`` and ``pileup_sigma_ratio`` (the ridge of displaced gel
    around a dent, as a fraction of the wide blur of the indentation beyond the skirt, and that
    blur's width over the skirt's), ``shear_decay_mm``, ``slip_rim_fraction``, ``bulge_gain_mm``,
    ``bulge_sigma_mm``. ``optics_downsample`` is the coarsening of the shading grid (1, 2 or 3;
    2 at the defaults, about 0.13 mm; 3 is about 15 % faster and looks the same, but shifts the
    contact-area features the closed-loop controller tests were tuned on).
    """

    height_px: int = 240
    width_px: int = 320
    mm_per_px: float = 0.063
    mm_per_px_y: float | None = None
    marker_pitch_mm: float = 1.42
    marker_radius_mm: float = 0.19
    marker_darkness: float = 0.78
    marker_rgb: _RGB = (34.0, 38.0, 8.0)
    marker_offset_px: tuple[float, float] = (0.0, 0.0)
    marker_jitter_mm: float = 0.02
    marker_seed: int = 0
    background_rgb: _RGB = (156.0, 164.0, 94.0)
    background_gain: float = 1.0
    vignette_strength: float = 0.15
    edge_tints_rgb: tuple[_RGB, _RGB, _RGB, _RGB] = (
        (0.0, -12.0, -90.0),
        (-30.0, -48.0, -18.0),
        (8.0, -18.0, -7.0),
        (-33.0, -25.0, -52.0),
    )
    edge_tint_width_frac: float = 0.08
    background_texture_dn: float = 2.5
    light_gain: float = 1.0
    light_rotation_deg: float = 0.0
    noise_std: float = 2.0
    noise_bank_size: int = 16
    noise_seed: int = 0
    skirt_sigma_mm: float = 0.22
    skirt_conformity_gain: float = 2.5
    pileup_gain: float = 1.0
    pileup_sigma_ratio: float = 2.5
    shear_decay_mm: float = 1.6
    slip_rim_fraction: float = 0.35
    bulge_gain_mm: float = 0.7
    bulge_sigma_mm: float = 0.9
    optics_downsample: int = 2

    def __post_init__(self) -> None:
        """Check ranges; a bad value raises ConfigError naming the field."""
        require(
            16 <= self.height_px <= 4096,
            f"RenderConfig.height_px must be in [16, 4096], got {self.height_px}",
        )
        require(
            16 <= self.width_px <= 4096, f"RenderConfig.width_px must be in [16, 4096], got {self.width_px}"
        )
        require(
            _finite(self.mm_per_px) and 0.005 <= self.mm_per_px <= 1.0,
            f"RenderConfig.mm_per_px must be in [0.005, 1] mm, got {self.mm_per_px}",
        )
        if self.mm_per_px_y is not None:
            require(
                _finite(self.mm_per_px_y) and 0.005 <= self.mm_per_px_y <= 1.0,
                f"RenderConfig.mm_per_px_y must be in [0.005, 1] mm or None, got {self.mm_per_px_y}",
            )
        require(
            _finite(self.marker_pitch_mm) and self.marker_pitch_mm > 4.0 * self.marker_radius_mm,
            f"RenderConfig.marker_pitch_mm must exceed 4 x marker_radius_mm, got {self.marker_pitch_mm}",
        )
        require(
            _finite(self.marker_radius_mm) and self.marker_radius_mm >= 0.0,
            f"RenderConfig.marker_radius_mm must be >= 0, got {self.marker_radius_mm}",
        )
        require(
            0.0 <= self.marker_darkness <= 1.0,
            f"RenderConfig.marker_darkness must be in [0, 1], got {self.marker_darkness}",
        )
        for name in ("marker_rgb", "background_rgb"):
            rgb = getattr(self, name)
            require(
                len(rgb) == 3 and all(_finite(v) and 0.0 <= v <= 255.0 for v in rgb),
                f"RenderConfig.{name} must be three values in [0, 255], got {rgb}",
            )
        require(
            len(self.edge_tints_rgb) == 4
            and all(
                len(t) == 3 and all(_finite(v) and abs(v) <= 255.0 for v in t) for t in self.edge_tints_rgb
            ),
            "RenderConfig.edge_tints_rgb must be four RGB triples (left, top, right, bottom) within +-255",
        )
        require(
            len(self.marker_offset_px) == 2
            and all(_finite(v) and abs(v) <= 64.0 for v in self.marker_offset_px),
            f"RenderConfig.marker_offset_px must be two values within +-64 px, got {self.marker_offset_px}",
        )
        checks: tuple[tuple[str, float, float, float], ...] = (
            ("marker_jitter_mm", self.marker_jitter_mm, 0.0, 0.5),
            ("background_gain", self.background_gain, 0.0, 4.0),
            ("vignette_strength", self.vignette_strength, 0.0, 1.0),
            ("edge_tint_width_frac", self.edge_tint_width_frac, 0.001, 1.0),
            ("background_texture_dn", self.background_texture_dn, 0.0, 50.0),
            ("light_gain", self.light_gain, 0.0, 10.0),
            ("light_rotation_deg", self.light_rotation_deg, -360.0, 360.0),
            ("noise_std", self.noise_std, 0.0, 50.0),
            ("skirt_sigma_mm", self.skirt_sigma_mm, 0.0, 5.0),
            ("skirt_conformity_gain", self.skirt_conformity_gain, 0.0, 20.0),
            ("pileup_gain", self.pileup_gain, 0.0, 5.0),
            ("pileup_sigma_ratio", self.pileup_sigma_ratio, 1.0, 10.0),
            ("shear_decay_mm", self.shear_decay_mm, 0.01, 20.0),
            ("slip_rim_fraction", self.slip_rim_fraction, 0.0, 1.0),
            ("bulge_gain_mm", self.bulge_gain_mm, 0.0, 10.0),
            ("bulge_sigma_mm", self.bulge_sigma_mm, 0.05, 10.0),
        )
        for name, value, lo, hi in checks:
            require(
                _finite(value) and lo <= value <= hi,
                f"RenderConfig.{name} must be in [{lo}, {hi}], got {value}",
            )
        require(
            1 <= self.noise_bank_size <= 256,
            f"RenderConfig.noise_bank_size must be in [1, 256], got {self.noise_bank_size}",
        )
        require(
            self.optics_downsample in (1, 2, 3),
            f"RenderConfig.optics_downsample must be 1, 2 or 3, got {self.optics_downsample}",
        )

    @property
    def pitch_y_mm(self) -> float:
        """Output pixel pitch along y in mm."""
        return self.mm_per_px if self.mm_per_px_y is None else self.mm_per_px_y

    @property
    def field_mm(self) -> tuple[float, float]:
        """Imaged gel area (height, width) in mm."""
        return self.height_px * self.pitch_y_mm, self.width_px * self.mm_per_px

    @classmethod
    def letac_dataset_224(cls) -> RenderConfig:
        """The LeTac-MPC authors' frames: a 240 x 320 (portrait) Mini view resized to 224 x 224."""
        return cls(height_px=224, width_px=224, mm_per_px=240 * 0.063 / 224, mm_per_px_y=320 * 0.063 / 224)


@dataclass(frozen=True)
class _Box:
    """Half-open pixel box [x0, x1) x [y0, y1) on the optics grid."""

    x0: int
    x1: int
    y0: int
    y1: int


class GelSightRenderer:
    """Renders GelSight-type RGB frames with ground truth from :class:`letac.types.ContactPatch`.

    Construction precomputes every static part (coordinate grids, background with vignetting,
    shading table, marker stamps, a bank of noisy frames with and without the reference marker
    dots), about 0.1 s; a frame then costs about a millisecond on one core: only the contact's
    bounding box is shaded and only markers that move or lie in that box are redrawn.
    Rendering is deterministic: the same patch and ``seq`` give the same image bit for bit.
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
        # Only the pixels some phase of the stamp darkens (a disc, not the whole square).
        support = stamps.reshape(_MARKER_PHASES, _MARKER_PHASES, -1).max(axis=(0, 1)) > 0.0
        pixel_offsets = (offsets[:, None] * self._padded_w + offsets[None, :]).reshape(-1)[support]
        self._stamp_index3 = (pixel_offsets[:, None] * 3 + np.arange(3)[None, :]).reshape(-1)
        weights = stamps.reshape(_MARKER_PHASES, _MARKER_PHASES, -1)[:, :, support]
        weights3 = np.repeat(weights, 3, axis=2)
        self._stamps3 = (weights3 * np.float32(cfg.marker_darkness)).astype(np.float32)
        self._marker_rgb3 = np.tile(np.asarray(cfg.marker_rgb, dtype=np.float32), int(support.sum()))
        self._draw_enabled = cfg.marker_darkness > 0.0 and cfg.marker_radius_mm > 0.0

        self._marker_ref_int = self._marker_grid_px()
        ref_ix, _, _ = self._stamp_anchor(self._marker_ref_int)
        self._ref_index3 = self._patch_index3(self._marker_ref_int)
        self._ref_anchor = ref_ix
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
        shape = (cfg.noise_bank_size, self._padded_h, self._padded_w, 3)
        plain = np.empty(shape, dtype=np.uint8)
        marked = np.empty(shape, dtype=np.uint8)
        for k in range(cfg.noise_bank_size):
            noisy = background + rng.standard_normal(background.shape, dtype=np.float32) * np.float32(
                cfg.noise_std
            )
            plain[k] = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
            marked[k] = plain[k]
            self._draw_markers(marked[k].reshape(-1), self._marker_ref_int)
        plain.setflags(write=False)
        marked.setflags(write=False)
        self._bank_plain_frames = plain
        self._bank_plain = plain.reshape(cfg.noise_bank_size, -1)
        self._bank_marked = marked

    # ------------------------------------------------------------------ static helpers
    def _marker_grid_px(self) -> NDArray[np.float32]:
        """Reference marker centres on the internal canvas (x, y) px, float32 (K, 2)."""
        cfg = self.config
        pitch = cfg.marker_pitch_mm
        field_h_mm, field_w_mm = cfg.field_mm
        n_cols = max(math.floor(field_w_mm / pitch + 1e-9), 1)
        n_rows = max(math.floor(field_h_mm / pitch + 1e-9), 1)
        xs_mm = (np.arange(n_cols) - (n_cols - 1) / 2.0) * pitch
        ys_mm = (np.arange(n_rows) - (n_rows - 1) / 2.0) * pitch
        gx, gy = np.meshgrid(xs_mm, ys_mm)
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        if cfg.marker_jitter_mm > 0.0:
            rng = np.random.default_rng(cfg.marker_seed)
            pts = pts + rng.normal(0.0, cfg.marker_jitter_mm, size=pts.shape)
        px = pts / self._pitch_mm
        px[:, 0] += self._centre_px[0] + cfg.marker_offset_px[0] / self._out_scale_x
        px[:, 1] += self._centre_px[1] + cfg.marker_offset_px[1] / self._out_scale_y
        return px.astype(np.float32)

    def _stamp_anchor(
        self, centres_px: NDArray[np.float32]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """Integer anchor pixel (flat index into the padded canvas) and sub-pixel phases.

        Centres are clamped to the padded canvas so a marker pushed far outside the view is
        drawn (invisibly) in the padding instead of out of bounds.
        """
        half = self._stamp_half
        x = np.clip(centres_px[:, 0] + self._pad, half, self._padded_w - half - 1.0)
        y = np.clip(centres_px[:, 1] + self._pad, half, self._padded_h - half - 1.0)
        ix = np.floor(x)
        iy = np.floor(y)
        px = np.rint((x - ix) * _MARKER_PHASES).astype(np.int64)
        py = np.rint((y - iy) * _MARKER_PHASES).astype(np.int64)
        ix_i = ix.astype(np.int64)
        iy_i = iy.astype(np.int64)
        carry_x = px >= _MARKER_PHASES
        carry_y = py >= _MARKER_PHASES
        ix_i = np.minimum(ix_i + carry_x, self._padded_w - half - 1)
        iy_i = np.minimum(iy_i + carry_y, self._padded_h - half - 1)
        px[carry_x] = 0
        py[carry_y] = 0
        return iy_i * self._padded_w + ix_i, px, py

    def _patch_index3(self, centres_px: NDArray[np.float32]) -> NDArray[np.int64]:
        """Flat (pixel x 3 + channel) indices of each marker's stamp patch, (K, S*S*3)."""
        anchor, _, _ = self._stamp_anchor(centres_px)
        return anchor[:, None] * 3 + self._stamp_index3[None, :]

    def _draw_markers(self, flat_canvas: NDArray[np.uint8], centres_px: NDArray[np.float32]) -> None:
        """Blend marker dots into the flattened padded canvas at their (sub-pixel) centres."""
        if not self._draw_enabled or centres_px.shape[0] == 0:
            return
        anchor, px, py = self._stamp_anchor(centres_px)
        index = anchor[:, None] * 3 + self._stamp_index3[None, :]  # (K, S*3)
        weights = self._stamps3[py, px]  # (K, S*3)
        old = flat_canvas.take(index).astype(np.float32)
        new = self._marker_rgb3 - old  # broadcast over markers, no copy of the colours
        new *= weights
        new += old
        new += np.float32(0.5)
        flat_canvas[index] = new.astype(np.uint8)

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
        forces); without it, the frame is a little faster to make.
        """
        bank_index = seq % self.config.noise_bank_size
        depth_full: NDArray[np.float32] | None = None
        mask_full: NDArray[np.bool_] | None = None
        disp = self._zero_disp
        optics = None
        if patch is not None and patch.gel_depth_mm > 0.0 and patch.squeeze_mm > 0.0:
            optics = self._contact_optics(patch)
        if optics is None or patch is None:
            canvas = self._bank_marked[bank_index].copy()
        else:
            box, depth_w, signed_w = optics
            disp = self._marker_displacement_px(patch, box, depth_w, signed_w)
            x0, x1, y0, y1 = self._canvas_region(box)
            redraw = self._markers_to_redraw(disp, x0, x1, y0, y1)
            if 2 * int(redraw.sum()) > redraw.size:
                # most markers move: start from the marker-free frame and draw them all
                canvas = self._bank_plain_frames[bank_index].copy()
                self._shade(canvas, box, depth_w, x0, x1, y0, y1)
                self._draw_markers(canvas.reshape(-1), self._marker_ref_int + disp)
            else:
                # a few markers move: erase their reference dots, shade, draw them anew
                canvas = self._bank_marked[bank_index].copy()
                flat = canvas.reshape(-1)
                if redraw.any() and self._draw_enabled:
                    restore = self._ref_index3[redraw].reshape(-1)
                    flat[restore] = self._bank_plain[bank_index].take(restore)
                self._shade(canvas, box, depth_w, x0, x1, y0, y1)
                if redraw.any():
                    self._draw_markers(flat, self._marker_ref_int[redraw] + disp[redraw])
            if with_truth:
                depth_full, mask_full = self._truth_maps(depth_w, signed_w, x0, x1, y0, y1)
        pad = self._pad
        view = canvas[pad : pad + self._height, pad : pad + self._width]
        if self._resize_output:
            image = cv2.resize(
                view, (self.config.width_px, self.config.height_px), interpolation=cv2.INTER_AREA
            )
        else:
            image = np.ascontiguousarray(view)
        truth: TactileTruth | None = None
        if with_truth:
            truth = self._make_truth(patch, self._marker_ref_int + disp, depth_full, mask_full)
        return TactileFrame(image=image, time_s=time_s, seq=seq, truth=truth)

    # ------------------------------------------------------------------ contact geometry
    def _contact_box(self, patch: ContactPatch, sigma_mm: float) -> _Box | None:
        """Optics-grid box covering the contact and its skirt, clipped to the image; None if outside."""
        ext_x, ext_y = footprint_half_extent_mm(patch.surface, max(patch.squeeze_mm, patch.gel_depth_mm))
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

    def _skirt_sigma_mm(self, patch: ContactPatch) -> float:
        kappa = min(max(patch.conformity, 0.0), 1.0)
        return self.config.skirt_sigma_mm * (1.0 + self.config.skirt_conformity_gain * kappa)

    def _contact_optics(
        self, patch: ContactPatch
    ) -> tuple[_Box, NDArray[np.float32], NDArray[np.float32]] | None:
        """Gel surface depth (with skirt) and signed contact clearance on the optics-grid box.

        Returns (box, depth_mm, signed_mm) where signed_mm = delta - h > 0 inside the contact.
        """
        sigma_mm = self._skirt_sigma_mm(patch)
        box = self._contact_box(patch, sigma_mm)
        if box is None:
            return None
        surface = patch.surface
        cx, cy = patch.center_mm
        xs = self._work_x_mm[box.x0 : box.x1] - np.float32(cx)
        ys = self._work_y_mm[box.y0 : box.y1] - np.float32(cy)
        theta = math.radians(surface.axis_deg)
        cos_t, sin_t = math.cos(theta), math.sin(theta)
        textured = surface.texture_amplitude_mm > 0.0
        if surface.kind is SurfaceKind.SPHERE:
            u: NDArray[np.float32] = xs[None, :]
            v: NDArray[np.float32] = ys[:, None]
        else:
            u = xs[None, :] * np.float32(cos_t) + ys[:, None] * np.float32(sin_t)
            v = ys[:, None] * np.float32(cos_t) - xs[None, :] * np.float32(sin_t)
        height = surface_height_mm(surface, u, v)
        if textured:
            sx, sy = patch.slip_mm
            origin = (float(xs[0]) - sx, float(ys[0]) - sy)
            height = height + texture_patch_mm(surface, self._work_pitch_mm, origin, (ys.size, xs.size))
        approach = max(patch.squeeze_mm, patch.gel_depth_mm)
        share = np.float32(patch.gel_depth_mm / approach)
        signed = np.ascontiguousarray(np.float32(approach) - height, dtype=np.float32)
        depth = np.maximum(signed, np.float32(0.0))
        depth *= share
        sigma_px = sigma_mm / self._work_pitch_mm
        cfg = self.config
        if sigma_px > 0.05:
            wide: NDArray[np.float32] | None = None
            if cfg.pileup_gain > 0.0 and sigma_px > 3.0:
                skirt, wide = self._blur_pair(depth, sigma_px, sigma_px * cfg.pileup_sigma_ratio)
            else:
                skirt = self._blur(depth, sigma_px)
                if cfg.pileup_gain > 0.0:
                    wide = self._blur(depth, sigma_px * cfg.pileup_sigma_ratio)
            kappa = np.float32(min(max(patch.conformity, 0.0), 1.0))
            draped = np.maximum(depth, skirt)
            if kappa > 0.0:
                draped += kappa * (skirt - draped)
            if wide is not None:
                # incompressible gel: displaced volume rises in a low ridge around the dent
                ridge = np.maximum(wide - draped, np.float32(0.0))
                draped -= np.float32(cfg.pileup_gain) * ridge
            depth = draped
        return box, np.ascontiguousarray(depth, dtype=np.float32), signed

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
    def _shade(
        self,
        canvas: NDArray[np.uint8],
        box: _Box,
        depth_w: NDArray[np.float32],
        x0: int,
        x1: int,
        y0: int,
        y1: int,
    ) -> None:
        """Add the three-light colour change of the dented gel to ``canvas`` inside the region."""
        # slope of z = -d: -(d[x+1] - d[x-1]) / (2 p); into LUT coordinates c + s * slope.
        k = -self._lut_scale / (2.0 * self._work_pitch_mm)
        map_x = cv2.Sobel(depth_w, cv2.CV_32F, 1, 0, ksize=1, scale=k, delta=self._lut_centre)
        map_y = cv2.Sobel(depth_w, cv2.CV_32F, 0, 1, ksize=1, scale=k, delta=self._lut_centre)
        delta_rgbx = cv2.remap(self._lut, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        delta_rgb = cv2.cvtColor(delta_rgbx, cv2.COLOR_RGBA2RGB)
        ds = self._ds
        if ds > 1:
            bh, bw = depth_w.shape
            delta_rgb = cv2.resize(delta_rgb, (bw * ds, bh * ds), interpolation=cv2.INTER_LINEAR)
            delta_rgb = delta_rgb[: y1 - y0, : x1 - x0]
        pad = self._pad
        region = canvas[pad + y0 : pad + y1, pad + x0 : pad + x1]
        cv2.add(region, delta_rgb, dst=region, dtype=cv2.CV_8U)  # in place, into the canvas view

    # ------------------------------------------------------------------ markers
    def _markers_to_redraw(
        self, disp: NDArray[np.float32], x0: int, x1: int, y0: int, y1: int
    ) -> NDArray[np.bool_]:
        """Markers that moved by more than 1/16 px or whose dot overlaps the shaded region."""
        moved = np.abs(disp).max(axis=1) > 1.0 / 16.0
        half = self._stamp_half + 1
        ref = self._marker_ref_int
        overlaps = (
            (ref[:, 0] + half >= x0)
            & (ref[:, 0] - half < x1)
            & (ref[:, 1] + half >= y0)
            & (ref[:, 1] - half < y1)
        )
        return np.asarray(moved | overlaps, dtype=np.bool_)

    def _marker_displacement_px(
        self, patch: ContactPatch, box: _Box, depth_w: NDArray[np.float32], signed_w: NDArray[np.float32]
    ) -> NDArray[np.float32]:
        """Marker displacement (K, 2) in internal pixels from shear (with partial slip) and bulge.

        The fields live on the marker-field grid: every ``stride``-th optics-grid pixel (cell j at
        optics pixel stride x j, about 0.25 mm), filled from the contact box by strided sampling.
        """
        cfg = self.config
        fh, fw = self._field_h, self._field_w
        st = self._field_stride
        pitch_f = st * self._work_pitch_mm
        ex0, ey0 = -(-box.x0 // st) * st, -(-box.y0 // st) * st
        sub_signed = signed_w[ey0 - box.y0 :: st, ex0 - box.x0 :: st]
        sub_depth = depth_w[ey0 - box.y0 :: st, ex0 - box.x0 :: st]
        jy, jx = ey0 // st, ex0 // st
        sh, sw = sub_signed.shape
        fields: list[NDArray[Any]] = []
        shear = np.asarray(patch.shear_mm, dtype=np.float32)
        has_shear = float(np.abs(shear).max()) > 0.0
        if has_shear:
            mask = np.zeros((fh, fw), dtype=np.uint8)
            inside = sub_signed > 0.0
            mask[jy : jy + sh, jx : jx + sw] = inside
            has_shear = bool(inside.any())
            if has_shear:
                fields.append(self._shear_factor_field(mask, patch.stick_ratio, pitch_f))
        has_bulge = cfg.bulge_gain_mm > 0.0
        if has_bulge:
            depth_f = np.zeros((fh, fw), dtype=np.float32)
            depth_f[jy : jy + sh, jx : jx + sw] = sub_depth
            sigma = cfg.bulge_sigma_mm / pitch_f
            smooth = cv2.GaussianBlur(depth_f, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
            scale = -cfg.bulge_gain_mm / (2.0 * pitch_f)
            fields.append(cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=1, scale=scale))
            fields.append(cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=1, scale=scale))
        if not fields:
            return self._zero_disp
        stacked = fields[0] if len(fields) == 1 else cv2.merge(fields)
        samples = cv2.remap(
            stacked,
            self._marker_field_x,
            self._marker_field_y,
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        ).reshape(self._marker_field_x.shape[1], -1)
        disp_mm = np.zeros((samples.shape[0], 2), dtype=np.float32)
        if has_shear:
            disp_mm += samples[:, :1] * shear[None, :]
        if has_bulge:
            disp_mm += samples[:, -2:]
        return disp_mm * np.float32(1.0 / self._pitch_mm)

    def _shear_factor_field(
        self, mask: NDArray[np.uint8], stick_ratio: float, pitch_mm: float
    ) -> NDArray[np.float32]:
        """Fraction of the stick-zone shear displacement carried by each gel point.

        Stick zone (distance from the rim >= (1 - c/a) x the largest such distance): 1. Slip
        annulus: rises smoothly from the rim value q' = 1 - (1 - q) sqrt(1 - c/a) to 1. Outside:
        q' exp(-distance / L_t).
        """
        cfg = self.config
        stick = min(max(stick_ratio, 0.0), 1.0)
        d_out = cv2.distanceTransform(1 - mask, cv2.DIST_L2, 3)
        rim = 1.0 - (1.0 - cfg.slip_rim_fraction) * math.sqrt(1.0 - stick)
        decay = np.float32(-pitch_mm / cfg.shear_decay_mm)
        field = np.exp(np.maximum(d_out - np.float32(0.5), np.float32(0.0)) * decay) * np.float32(rim)
        if stick < 1.0:
            d_in = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
            threshold = (1.0 - stick) * float(d_in.max())
            t = np.clip(d_in * np.float32(1.0 / max(threshold, 1e-6)), 0.0, 1.0)
            ramp = np.float32(rim) + np.float32(1.0 - rim) * (t * t * (3.0 - 2.0 * t))
            out = np.where(mask > 0, ramp, field)
        else:
            out = np.where(mask > 0, np.float32(1.0), field)
        return np.ascontiguousarray(out, dtype=np.float32)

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


def benchmark_patches(n: int = 24, seed: int = 0) -> list[ContactPatch]:
    """A deterministic mix of realistic contacts (spheres, cylinders, boxes, soft and textured
    objects, shear and partial slip) of the sizes the grasp simulator produces; for benchmarks."""
    rng = np.random.default_rng(seed)
    patches: list[ContactPatch] = []
    kinds = (
        SurfaceKind.SPHERE,
        SurfaceKind.CYLINDER,
        SurfaceKind.BOX,
        SurfaceKind.ELLIPSOID,
        SurfaceKind.FLAT,
    )
    for i in range(n):
        kind = kinds[i % len(kinds)]
        conformity = float(rng.choice([0.0, 0.3, 0.7, 0.9]))
        gel_depth = float(rng.uniform(0.15, 0.9)) * (1.0 - 0.7 * conformity)
        squeeze = gel_depth / max(1.0 - conformity, 0.1)
        spec = SurfaceSpec(
            kind=kind,
            radius_mm=float(rng.uniform(4.0, 25.0)),
            radius2_mm=float(rng.uniform(6.0, 30.0)),
            size_mm=(float(rng.uniform(6.0, 30.0)), float(rng.uniform(6.0, 30.0))),
            fillet_mm=float(rng.uniform(0.5, 3.0)),
            axis_deg=float(rng.uniform(-90.0, 90.0)),
            texture_amplitude_mm=float(rng.choice([0.0, 0.0, 0.02])),
            texture_wavelength_mm=float(rng.uniform(0.5, 2.0)),
            texture_seed=i,
        )
        shear = rng.normal(0.0, 0.25, size=2)
        patches.append(
            ContactPatch(
                surface=spec,
                gel_depth_mm=gel_depth,
                squeeze_mm=squeeze,
                conformity=conformity,
                center_mm=(float(rng.uniform(-3.0, 3.0)), float(rng.uniform(-2.0, 2.0))),
                shear_mm=(float(shear[0]), float(shear[1])),
                stick_ratio=float(rng.uniform(0.3, 1.0)),
                slip_mm=(0.0, 0.0),
                normal_force_n=float(rng.uniform(2.0, 20.0)),
                shear_force_n=(float(rng.normal(0.0, 2.0)), float(rng.normal(0.0, 2.0))),
            )
        )
    return patches


def benchmark_render_fps(n_frames: int = 300, repeats: int = 5, *, with_truth: bool = True) -> float:
    """Median frames per second of :class:`GelSightRenderer` at 240 x 320 over realistic patches.

    Each repeat renders ``n_frames`` frames cycling through :func:`benchmark_patches` (one frame
    in eight without contact, as between grasps), with ground truth unless ``with_truth`` is
    False. Runs in the calling thread; pin the process to one core for a one-core figure.
    """
    renderer = GelSightRenderer(RenderConfig())
    patches: list[ContactPatch | None] = list(benchmark_patches())
    patches = [None if i % 8 == 7 else p for i, p in enumerate(patches)]
    renderer.render(patches[0], seq=0, with_truth=with_truth)  # warm caches (texture tiles)
    for p in patches:
        renderer.render(p, seq=1, with_truth=with_truth)
    rates: list[float] = []
    for _ in range(max(repeats, 1)):
        start = time.perf_counter()
        for i in range(n_frames):
            renderer.render(patches[i % len(patches)], seq=i, time_s=i / 25.0, with_truth=with_truth)
        elapsed = time.perf_counter() - start
        rates.append(n_frames / max(elapsed, 1e-12))
    return float(statistics.median(rates))
