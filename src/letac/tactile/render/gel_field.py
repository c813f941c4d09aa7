"""The gel's response to a contact, on the renderer's grids: the dent and the tangential field.

:class:`GelField` owns what :class:`~letac.tactile.render.renderer.GelSightRenderer` needs from
the mechanics of the gel surface for one :class:`~letac.types.ContactPatch`:

1. the dent (:meth:`GelField.contact`): the object surface height h over a bounding box of the
   contact on the optics grid (plus the sag r^2 / (2 R_d) of a domed pad about the contact
   point), the gel's share ``gel_depth / squeeze`` of the local approach,
   d = (d_g / delta) max(delta - h, 0), and the skirt the continuum drapes around it
   (d_f = max(d, G_sigma * d), softened by the conformity, plus the pile-up ridge). Everything
   scales with the share, so it is made at unit share (phi) and cached per pose, box and approach
   resolved to 0.5 % (``_APPROACH_STEP``): d_f = share * phi. A patch with a ``compliance`` (a
   pad that bears load as a thin incompressible layer) divides the draped overlap between gel
   and object by wavelength instead, d_f = F^-1[s(k) F[d_o]] with the gel's share s(k) of
   ``letac.physics.gel_compliance`` (no conformity blend: the division is what softens a soft
   object's dent), over the whole footprint and the layer's thickness round it. A textured
   surface lies behind its highest asperity; the contact moves in front of the peaks by the
   texture the gel fills at the contact's mean pressure
   (:meth:`GelField.texture_fill_mm`, ``letac.physics.rough_contact``);
2. the marker field (:meth:`GelField.marker_displacement_px`): the stick zone's shear with the
   Cattaneo-Mindlin slip annulus (decaying outside the contact over ``shear_decay_mm``) and the
   bulge of the squeezed, incompressible gel (u_b = -beta grad(G * d_f)), evaluated at the marker
   centres only (bilinear sampling of the marker-field grid, about 0.25 mm).

Symbol table (paper / DESIGN symbol -> code name -> unit):

=================  ===========================  ==========================================
symbol             code name                    unit
=================  ===========================  ==========================================
delta              ``squeeze_mm``               mm, total approach of object and gel
d_g                ``gel_depth_mm``             mm, deepest gel indentation
kappa              ``conformity``               -, 0 rigid .. 1 softer than the gel
R_d                ``gel_dome_radius_mm``       mm, curvature radius of a domed pad (inf: flat)
sigma_s            ``skirt_sigma_mm``           mm
u_t                ``shear_mm``                 mm, tangential displacement of the stick zone
theta              ``twist_rad``                rad, turn of the stick zone about the centre
c / a              ``stick_ratio``              -, stick radius over contact radius
L_t                ``shear_decay_mm``           mm
q                  ``slip_rim_fraction``        -, rim displacement / stick displacement at gross slip
beta               ``bulge_gain_mm``            mm
sigma_b            ``bulge_sigma_mm``           mm
d_g / delta        ``share``                    -, the gel's share of the approach
phi                ``GelGeometry.phi``          mm, gel surface depth at unit share
d_o                (the draped overlap)         mm, approach less the gap, draped
s(k)               ``gel_share_spectrum``       -, the gel's share of wavenumber k
=================  ===========================  ==========================================
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import scipy.fft
from numpy.typing import NDArray

from letac.physics.gel_compliance import gel_share_spectrum
from letac.physics.rough_contact import full_contact_pressure, texture_contact_fraction
from letac.tactile.render.config import RenderConfig
from letac.tactile.render.shapes import (
    footprint_half_extent_mm,
    surface_height_mm,
    texture_fill_mm,
    texture_patch_mm,
)
from letac.types import ContactCompliance, ContactPatch, SurfaceKind

__all__ = ["GelContact", "GelField", "GelGeometry", "OpticsGrid"]

#: Resolution of the approach (relative, log steps of 0.5 %: within +-0.25 %) and of the
#: conformity for the gel geometry: patches closer than that share it (scaled by their own
#: depth share), so a held, slowly relaxing grasp reuses it frame after frame.
_APPROACH_STEP = 0.005
_CONFORMITY_STEP = 1e-3


@dataclass(frozen=True, eq=False)
class OpticsGrid:
    """The renderer's grids: the internal square-pixel canvas (``width`` x ``height`` px of
    ``pitch_mm``), the optics grid ``downsample`` times coarser (``work_w`` x ``work_h`` cells of
    ``work_pitch_mm``; cell centres ``work_x_mm``/``work_y_mm`` from the pad centre) and the
    marker-field grid, the optics grid decimated by ``field_stride`` (``field_w`` x ``field_h``)."""

    pitch_mm: float
    width: int
    height: int
    downsample: int
    work_w: int
    work_h: int
    work_pitch_mm: float
    work_x_mm: NDArray[np.float32]
    work_y_mm: NDArray[np.float32]
    field_stride: int
    field_h: int
    field_w: int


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
class GelGeometry:
    """The gel's response to one contact pose, optics box and resolved approach, at unit depth
    share: ``phi`` (mm) on the optics ``box`` (canvas ``region``), the depth being share x phi;
    the surface ``height`` (mm) on the box; ``bulge_unit`` the markers' bulge displacement at
    unit share (mm, (K, 2)); ``inside_cells`` the contact cells of the marker-field grid from
    ``shear_origin``, and from them the contact data of the shear field at the markers (None: no
    contact cell), made once asked for (:meth:`GelField.shear_data`: a grasp without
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
class GelContact:
    """One frame's contact: its ``geometry``, the exact ``approach_mm`` and the gel's depth
    ``share`` (depth = share x phi)."""

    geometry: GelGeometry
    approach_mm: float
    share: float


class GelField:
    """The gel surface's dent and tangential field for contact patches (module docstring).

    ``marker_ref_px`` (K, 2) float32 are the reference marker centres on the internal canvas.
    Caches are pure functions of their keys, so results do not depend on what was computed
    before; a grasp keeps its pose for many frames: pose (surface, centre, dome, slip) and optics
    box -> surface height; pose, box, resolved approach and conformity -> gel geometry.
    """

    def __init__(self, config: RenderConfig, grid: OpticsGrid, marker_ref_px: NDArray[np.float32]) -> None:
        self.config = config
        self._pitch_mm = grid.pitch_mm
        self._width, self._height = grid.width, grid.height
        self._ds = grid.downsample
        self._work_w, self._work_h = grid.work_w, grid.work_h
        self._work_pitch_mm = grid.work_pitch_mm
        self._work_x_mm, self._work_y_mm = grid.work_x_mm, grid.work_y_mm
        self._field_stride = st = grid.field_stride
        self._field_h, self._field_w = grid.field_h, grid.field_w
        ds = grid.downsample
        self._zero_disp = np.zeros_like(marker_ref_px)
        # marker centres on the marker-field grid (cell j = optics pixel stride x j), as remap maps
        work_x = (marker_ref_px[:, 0] - (ds - 1) / 2.0) / ds
        work_y = (marker_ref_px[:, 1] - (ds - 1) / 2.0) / ds
        self._marker_field_x = np.ascontiguousarray((work_x / st).reshape(1, -1), dtype=np.float32)
        self._marker_field_y = np.ascontiguousarray((work_y / st).reshape(1, -1), dtype=np.float32)
        # marker centres in pad mm (the frame of ContactPatch.center_mm), for the twist field
        wp = grid.work_pitch_mm
        self._marker_mm = np.stack(
            [float(grid.work_x_mm[0]) + work_x * wp, float(grid.work_y_mm[0]) + work_y * wp], axis=1
        ).astype(np.float32)
        self._init_marker_sampling()
        self._height_cache: dict[tuple[Any, ...], NDArray[np.float32]] = {}
        self._height_box: dict[tuple[Any, ...], _Box] = {}  # untextured pose -> box seen first
        self._geometry_cache: dict[tuple[Any, ...], GelGeometry] = {}
        #: (padded grid, compliance) -> the gel's share of each wavelength of the overlap.
        self._share_spectra: dict[tuple[Any, ...], NDArray[np.float64]] = {}
        self._smooth_areas: dict[tuple[Any, ...], float] = {}  # pose, resolved approach -> mm^2

    # ------------------------------------------------------------------ marker sampling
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

    # ------------------------------------------------------------------ contact geometry
    def _contact_box(
        self, patch: ContactPatch, approach_mm: float, reach_mm: float, *, clip: bool = True
    ) -> _Box | None:
        """Optics-grid box covering the contact and ``reach_mm`` round it (its skirt), clipped to
        the image (unless ``clip`` is False: then it may reach beyond it); None if outside."""
        ext_x, ext_y = footprint_half_extent_mm(patch.surface, approach_mm)
        if math.isfinite(patch.gel_dome_radius_mm):
            # the dome's sag alone closes the gap beyond sqrt(2 R_d approach) (texture peaks aside)
            depth = approach_mm + 3.0 * patch.surface.texture_amplitude_mm
            reach = math.sqrt(2.0 * patch.gel_dome_radius_mm * depth)
            ext_x, ext_y = min(ext_x, reach), min(ext_y, reach)
        margin = reach_mm + 2.0 * self._work_pitch_mm
        cx, cy = patch.center_mm
        wp = self._work_pitch_mm
        x_first = float(self._work_x_mm[0])
        y_first = float(self._work_y_mm[0])
        x0 = math.floor((cx - ext_x - margin - x_first) / wp)
        x1 = math.ceil((cx + ext_x + margin - x_first) / wp) + 1
        y0 = math.floor((cy - ext_y - margin - y_first) / wp)
        y1 = math.ceil((cy + ext_y + margin - y_first) / wp) + 1
        if not clip:
            return _Box(x0, x1, y0, y1)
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
        xs = self._work_x_mm[box.x0 : box.x1] - np.float32(patch.center_mm[0])
        ys = self._work_y_mm[box.y0 : box.y1] - np.float32(patch.center_mm[1])
        height = self._height_at(patch, xs, ys)
        height.setflags(write=False)
        return height

    def _pad_coords_over(
        self, patch: ContactPatch, box: _Box
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Pad coordinates (mm from the contact centre) of the cell centres of an optics-grid box
        that may reach beyond the view (they continue the grid's): (xs (W,), ys (H,))."""
        wp = self._work_pitch_mm
        x_first, y_first = float(self._work_x_mm[0]), float(self._work_y_mm[0])
        xs = (x_first + wp * np.arange(box.x0, box.x1) - patch.center_mm[0]).astype(np.float32)
        ys = (y_first + wp * np.arange(box.y0, box.y1) - patch.center_mm[1]).astype(np.float32)
        return xs, ys

    def _height_over(self, patch: ContactPatch, box: _Box) -> NDArray[np.float32]:
        """The surface height (mm, texture included) over an optics-grid box that may reach
        beyond the view (its cell centres continue the grid's)."""
        return self._height_at(patch, *self._pad_coords_over(patch, box))

    def _height_at(
        self, patch: ContactPatch, xs: NDArray[np.float32], ys: NDArray[np.float32]
    ) -> NDArray[np.float32]:
        """The surface height (mm, texture included, moved by the slip) over the grid of pad
        coordinates ``xs`` (W,) by ``ys`` (H,) relative to the contact centre."""
        height = self._smooth_height(patch, xs, ys)
        surface = patch.surface
        if surface.texture_amplitude_mm > 0.0:
            sx, sy = patch.slip_mm
            origin = (float(xs[0]) - sx, float(ys[0]) - sy)
            height = height + texture_patch_mm(surface, self._work_pitch_mm, origin, (ys.size, xs.size))
        return np.ascontiguousarray(height, dtype=np.float32)

    @staticmethod
    def _smooth_height(
        patch: ContactPatch, xs: NDArray[np.float32], ys: NDArray[np.float32]
    ) -> NDArray[np.float32]:
        """The untextured gap (mm) between the object and the undeformed gel over the grid of
        pad coordinates ``xs`` (W,) by ``ys`` (H,) relative to the contact centre: the surface's
        height above its lowest point, plus the dome's sag about the contact point."""
        surface = patch.surface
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
        return np.asarray(height, dtype=np.float32)

    def covered_fraction(self, patch: ContactPatch, gap_mm: float, stride: int = 4) -> float:
        """Fraction (0..1) of the view over which the object lies within ``gap_mm`` of the gel:
        where its untextured surface, pressed the patch's approach in, is closer to the
        undeformed (domed) gel than ``gap_mm`` (0: the footprint itself), on every ``stride``-th
        optics-grid node (texture, at most a few hundredths of a mm, left out). A near patch
        (``squeeze_mm`` <= 0, :class:`letac.types.ContactPatch`) lies ``-squeeze_mm`` off the gel,
        so it covers what lies within ``gap_mm + squeeze_mm``."""
        xs = self._work_x_mm[::stride] - np.float32(patch.center_mm[0])
        ys = self._work_y_mm[::stride] - np.float32(patch.center_mm[1])
        height = self._smooth_height(patch, xs, ys)
        approach = patch.squeeze_mm if patch.squeeze_mm <= 0.0 else max(patch.squeeze_mm, patch.gel_depth_mm)
        return float(np.count_nonzero(height < np.float32(approach + gap_mm))) / height.size

    def texture_fill_mm(self, patch: ContactPatch) -> float:
        """How far in front of a textured surface's peaks the gel's contact lies (mm,
        :func:`letac.tactile.render.shapes.texture_fill_mm`): the depth of texture the gel fills
        when it touches the share of it the contact's mean pressure gives
        (:func:`letac.physics.rough_contact.texture_contact_fraction`), the pressure being the
        normal force over the smooth surface's contact area (the dome's and the face's,
        unclipped by the view), E* the patch's ``contact_modulus_mpa``. 0 for a smooth surface,
        without a force or without E* (a patch that does not say it): the peaks' plane then sits
        at the approach."""
        surface = patch.surface
        combined = patch.contact_modulus_mpa
        if surface.texture_amplitude_mm <= 0.0 or patch.normal_force_n <= 0.0 or not combined > 0.0:
            return 0.0
        area_mm2 = self._smooth_contact_area_mm2(patch)
        if area_mm2 <= 0.0:
            return 0.0
        full = full_contact_pressure(surface.texture_amplitude_mm, surface.texture_wavelength_mm, combined)
        fraction = texture_contact_fraction(patch.normal_force_n / area_mm2, full)
        return texture_fill_mm(surface, self._work_pitch_mm, fraction)

    def _smooth_contact_area_mm2(self, patch: ContactPatch) -> float:
        """The smooth surface's contact area (mm^2) at the patch's approach, resolved to
        ``_APPROACH_STEP``: where its untextured height, with the dome's sag, lies within the
        approach, over the unclipped box of the footprint (cached per pose and approach)."""
        approach = max(patch.squeeze_mm, patch.gel_depth_mm)
        level = round(math.log(approach) / _APPROACH_STEP)
        smooth = dataclasses.replace(patch.surface, texture_amplitude_mm=0.0)
        key = (smooth, patch.center_mm, patch.gel_dome_radius_mm, level)
        area = self._smooth_areas.get(key)
        if area is None:
            resolved = math.exp(level * _APPROACH_STEP)
            box = self._contact_box(patch, resolved, 0.0, clip=False)
            assert box is not None  # an unclipped box always exists
            height = self._smooth_height(patch, *self._pad_coords_over(patch, box))
            wp = self._work_pitch_mm
            area = float(np.count_nonzero(height < np.float32(resolved))) * wp * wp
            if len(self._smooth_areas) >= 64:
                self._smooth_areas.clear()
            self._smooth_areas[key] = area
        return area

    def contact(self, patch: ContactPatch) -> GelContact | None:
        """The patch's contact on the gel this frame, None when it misses the view.

        The gel geometry (draped depth shape phi, the contact mask and distances of the shear
        field, the marker bulge) is cached per pose, optics box, approach resolved to
        ``_APPROACH_STEP`` (relative), conformity to ``_CONFORMITY_STEP`` and compliance, so a
        held grasp reuses it frame after frame; the depth is share x phi with the exact gel depth
        (with a compliance: phi divided by wavelength, scaled to the exact approach), and the
        truth's contact mask uses the exact approach.
        """
        cfg = self.config
        compliance = patch.compliance
        approach = max(patch.squeeze_mm, patch.gel_depth_mm) + self.texture_fill_mm(patch)
        level = round(math.log(approach) / _APPROACH_STEP)
        approach_resolved = math.exp(level * _APPROACH_STEP)
        if compliance is None:
            kappa_level = round(min(max(patch.conformity, 0.0), 1.0) / _CONFORMITY_STEP)
            reach_mm = 0.0
        else:  # the split by wavelength replaces the conformity's blend
            kappa_level = 0
            reach_mm = compliance.gel_thickness_mm
        kappa = kappa_level * _CONFORMITY_STEP
        sigma_mm = cfg.skirt_sigma_mm * (1.0 + cfg.skirt_conformity_gain * kappa)
        reach_mm = max(reach_mm, 3.0 * sigma_mm)
        box = self._contact_box(patch, approach_resolved, reach_mm)
        if box is None:
            return None
        surface = patch.surface
        cx, cy = patch.center_mm
        slip = patch.slip_mm if surface.texture_amplitude_mm > 0.0 else None
        key = (surface, cx, cy, patch.gel_dome_radius_mm, slip, box, level, kappa_level, compliance)
        geometry = self._geometry_cache.get(key)
        if geometry is None:
            if compliance is None:
                geometry = self._geometry(patch, box, approach_resolved, sigma_mm, kappa)
            else:
                geometry = self._split_geometry(patch, box, approach_resolved, sigma_mm, reach_mm, compliance)
            if len(self._geometry_cache) >= 8:
                self._geometry_cache.clear()
            self._geometry_cache[key] = geometry
        # the split gives the gel's dent itself; otherwise phi is at unit share
        depth = approach if compliance is not None else patch.gel_depth_mm
        return GelContact(geometry=geometry, approach_mm=approach, share=depth / geometry.approach_mm)

    def _geometry(
        self, patch: ContactPatch, box: _Box, approach_mm: float, sigma_mm: float, kappa: float
    ) -> GelGeometry:
        """Draped gel depth per unit share for a pose, box and (resolved) approach."""
        height = self._surface_height(patch, box)
        dent = np.maximum(np.float32(approach_mm) - height, np.float32(0.0))
        phi = self._drape(dent, sigma_mm / self._work_pitch_mm, kappa)
        phi.setflags(write=False)
        return self._make_geometry(box, approach_mm, phi, height)

    def _make_geometry(
        self, box: _Box, approach_mm: float, phi: NDArray[np.float32], height: NDArray[np.float32]
    ) -> GelGeometry:
        """The geometry of a dent ``phi`` (mm) on ``box`` over the surface ``height`` (mm): its
        marker bulge and its contact cells on the marker-field grid (where the surface lies
        below ``approach_mm``)."""
        st = self._field_stride
        ex0, ey0 = -(-box.x0 // st) * st, -(-box.y0 // st) * st
        cells = (slice(ey0 - box.y0, None, st), slice(ex0 - box.x0, None, st))
        origin = (ey0 // st, ex0 // st)
        return GelGeometry(
            box=box,
            region=self._canvas_region(box),
            approach_mm=approach_mm,
            phi=phi,
            height=height,
            bulge_unit=self._bulge_at_markers(phi[cells], origin),
            inside_cells=height[cells] < np.float32(approach_mm),
            shear_origin=origin,
        )

    def _split_geometry(
        self,
        patch: ContactPatch,
        box: _Box,
        approach_mm: float,
        sigma_mm: float,
        reach_mm: float,
        compliance: ContactCompliance,
    ) -> GelGeometry:
        """The gel's dent for a pose, box and (resolved) approach where the gel and the object
        divide the overlap by wavelength (:func:`letac.physics.gel_compliance.gel_share_spectrum`):
        the draped overlap (no conformity blend) filtered by the gel's share, computed over the
        whole footprint and ``reach_mm`` round it, also where that leaves the view, then cropped
        to ``box``."""
        whole = self._contact_box(patch, approach_mm, reach_mm, clip=False)
        assert whole is not None  # an unclipped box always exists
        height_whole = self._height_over(patch, whole)
        overlap = np.maximum(np.float32(approach_mm) - height_whole, np.float32(0.0))
        draped = self._drape(overlap, sigma_mm / self._work_pitch_mm, 0.0).astype(np.float64)
        rows, cols = draped.shape
        padded = (scipy.fft.next_fast_len(2 * rows, real=True), scipy.fft.next_fast_len(2 * cols, real=True))
        spectrum_key = (padded, compliance)
        share = self._share_spectra.get(spectrum_key)
        if share is None:
            share = gel_share_spectrum(compliance, padded, self._work_pitch_mm)
            if len(self._share_spectra) >= 8:
                self._share_spectra.clear()
            self._share_spectra[spectrum_key] = share
        dent = scipy.fft.irfft2(scipy.fft.rfft2(draped, s=padded) * share, s=padded)[:rows, :cols]
        crop = (slice(box.y0 - whole.y0, box.y1 - whole.y0), slice(box.x0 - whole.x0, box.x1 - whole.x0))
        phi = np.ascontiguousarray(dent[crop], dtype=np.float32)
        phi.setflags(write=False)
        height = np.ascontiguousarray(height_whole[crop], dtype=np.float32)
        height.setflags(write=False)
        return self._make_geometry(box, approach_mm, phi, height)

    def shear_data(self, geometry: GelGeometry) -> _ShearData | None:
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

    def marker_displacement_px(self, patch: ContactPatch, contact: GelContact) -> NDArray[np.float32]:
        """Marker displacement (K, 2) in internal pixels: shear and twist (with partial slip) and
        bulge."""
        sx, sy = patch.shear_mm
        twist = patch.twist_rad
        disp_mm: NDArray[np.float32] | None = None
        moving = sx != 0.0 or sy != 0.0 or twist != 0.0
        shear_data = self.shear_data(contact.geometry) if moving else None
        if shear_data is not None:
            factor = self._shear_factor_at_markers(shear_data, patch.stick_ratio)
            disp_mm = factor[:, None] * np.array([sx, sy], dtype=np.float32)
            if twist != 0.0:
                # the stuck region turns about the contact centre: d = theta x r, carried as the shear
                r = self._marker_mm - np.array(patch.center_mm, dtype=np.float32)
                disp_mm += (np.float32(twist) * factor)[:, None] * np.stack([-r[:, 1], r[:, 0]], axis=1)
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
