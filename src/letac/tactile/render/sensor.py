"""The simulated GelSight as the simulator uses it: synthetic, or calibrated on a real sensor.

:class:`SimulatedGelSight` is the one renderer interface the simulated world, the collector,
the Gymnasium environment and the evaluation use (``render``, ``reference_frame``, ``stream``,
``frame_shape``). Without a profile it is :class:`~letac.tactile.render.renderer.GelSightRenderer`
(synthetic background, dots and noise). With a :class:`~letac.tactile.render.profile.SensorProfile`
it is example-based, as Taxim builds its images on real frames:

    I = J_q( W_{g_m u}(B_k) + g_s * S - k_d * D + k_p * d )

* ``B_k``: frame ``k`` of one real no-contact recording of the profile's bank (one recording per
  trial, frames cycled by ``seq``): the real sensor's background, lattice, dots, noise and JPEG
  artefacts;
* ``W_u``: the gel surface's tangential motion ``u`` (shear with Cattaneo-Mindlin partial slip,
  and bulge, from the physics through the synthetic renderer's marker field, scaled by the
  fitted gain ``g_m``), applied as a backward warp, so the real dots move as the gel does;
* ``S``: the synthetic slope shading of the contact (the synthetic renderer's image minus its
  no-contact image, markers off and noise off), scaled per channel by ``g_s``;
* ``D``: the darkening of the view in contact, uniform: ``k_d`` per channel (a black object's)
  times ``1 - rho`` (``rho``: the object's ``surface.reflectance_rgb``, the light it sends back
  through the coating) times the cover ``min(A / A_sat, 1)``, ``A`` the fraction of the view
  over which the object lies within ``g_d`` of the gel. The real frames darken almost uniformly
  under a block (3D print: 10.4 DN in red at the centre, 8.1 DN in the top and bottom rows),
  also where the dome's sag keeps the block's face off the gel, and by as much at the first
  recorded frame as 0.9 mm of opening past the slip (letac-real-dev, background outside the
  imprint: -8.9 to -10.8 DN in red over the window): the darkening is the light the object's
  face keeps from the gel where it is close, not a measure of how hard it presses;
* ``d``: the gel's dent at each pixel (mm, pressed in only; the renderer's
  :meth:`~letac.tactile.render.renderer.GelSightRenderer.dent_map_mm`), and ``k_p`` the pressed
  coating's colour change per mm of it, per channel, whatever the object: the authors' frames
  darken inside a contact beyond the darkening of the whole view, most under the stiff blocks
  that press the gel deepest (inside minus just outside the imprint, no load, R/G/B: 3D print
  -5.0 / -4.7 / +0.5 DN, hard rubber -4.2 / -2.4 / -0.1, gel -2.9 / -1.4 / -1.1, soft rubber
  -2.1 / -0.7 / -1.4; letac-real-dev);
* ``J_q``: JPEG re-compression at the recordings' quality ``q``.

Symbol table (symbol -> code name -> unit): see :mod:`letac.tactile.render.profile`; ``u`` ->
``field`` (output px), ``S`` -> ``shading`` (DN), ``A / A_sat`` -> :meth:`SimulatedGelSight.cover`,
``g_d`` -> ``SensorProfile.darkening_gap_mm`` (mm).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.physics.contact import GelSpec
from letac.tactile.render.config import RenderConfig
from letac.tactile.render.profile import BackgroundBank, SensorProfile
from letac.tactile.render.renderer import GelSightRenderer
from letac.tactile.render.stream import GelSightStream
from letac.types import ContactPatch, TactileFrame

__all__ = ["SimulatedGelSight", "pad_gel", "profile_render_config"]


def profile_render_config(profile: SensorProfile, base: RenderConfig | None = None) -> RenderConfig:
    """The synthetic renderer behind a profile: the profile's geometry, no dots, no noise, a flat
    mid-grey gel (only its contact signal is used), and the profile's mechanics overrides."""
    base = base or RenderConfig()
    fields = {f.name for f in dataclasses.fields(RenderConfig)}
    overrides = {k: v for k, v in profile.render_overrides.items() if k in fields}
    unknown = sorted(set(profile.render_overrides) - fields)
    require(not unknown, f"sensor profile {profile.name}: unknown render_overrides key {unknown[:1]}")
    replace: Any = dataclasses.replace  # the overrides are checked against the fields above
    return replace(
        base,
        height_px=profile.height_px,
        width_px=profile.width_px,
        mm_per_px=profile.mm_per_px,
        mm_per_px_y=profile.mm_per_px_y,
        marker_darkness=0.0,
        marker_jitter_mm=0.0,
        noise_std=0.0,
        background_rgb=(128.0, 128.0, 128.0),
        background_gain=1.0,
        vignette_strength=0.0,
        edge_tints_rgb=((0.0, 0.0, 0.0),) * 4,
        background_texture_dn=0.0,
        colour_response_dn=profile.colour_response_dn,
        **overrides,
    )


class SimulatedGelSight:
    """A simulated tactile sensor (see the module docstring).

    ``SimulatedGelSight(config)`` is synthetic; ``SimulatedGelSight(config, profile=(p, bank),
    recording=k)`` renders on recording ``k % n`` of the profile's bank (choose one per trial).
    :meth:`stream` gives an incremental sensor for one episode with the same frames (the
    synthetic part within one grey level).
    """

    def __init__(
        self,
        config: RenderConfig | None = None,
        profile: tuple[SensorProfile, BackgroundBank] | None = None,
        *,
        recording: int = 0,
        renderer: GelSightRenderer | None = None,
    ) -> None:
        """Build the synthetic renderer (or use ``renderer``) and the profile's static maps."""
        self.profile: SensorProfile | None = None
        self._bank: BackgroundBank | None = None
        if profile is not None:
            self.profile, self._bank = profile
            config = profile_render_config(self.profile, config)
        self._renderer = renderer if renderer is not None else GelSightRenderer(config)
        self.config: RenderConfig = self._renderer.config
        if self.profile is not None:
            size = (self.config.height_px, self.config.width_px)
            require(
                size == (self.profile.height_px, self.profile.width_px),
                f"the renderer draws {size[1]}x{size[0]} frames but sensor profile {self.profile.name} is "
                f"{self.profile.width_px}x{self.profile.height_px}; build it with profile_render_config",
            )
        self.recording = int(recording)
        if self._bank is not None:
            self._init_profile()

    # ------------------------------------------------------------------ public API
    @property
    def renderer(self) -> GelSightRenderer:
        """The synthetic renderer (physics-driven contact signal; the whole frame without a
        profile)."""
        return self._renderer

    @property
    def frame_shape(self) -> tuple[int, int]:
        """(height, width) of the frames, px."""
        return int(self.config.height_px), int(self.config.width_px)

    @property
    def gel(self) -> GelSpec:
        """The gel pad the contact mechanics must use with this sensor (its profile's; the
        default flat XP-565 layer for the synthetic sensor)."""
        return self.profile.gel if self.profile is not None else GelSpec()

    def with_recording(self, recording: int) -> SimulatedGelSight:
        """The same sensor on another recording of the bank (sharing the precomputed tables)."""
        clone = self.__class__.__new__(self.__class__)
        clone.__dict__.update(self.__dict__)
        clone.recording = int(recording)
        if self._bank is not None:
            clone._frames = self._bank.groups[clone.recording % len(self._bank.groups)]
        return clone

    def stream(self, shading_tolerance_dn: float = 0.5) -> SimulatedGelSight:
        """An incremental sensor for one episode (its own canvases, the same tables)."""
        clone = self.with_recording(self.recording)
        clone._renderer = GelSightStream.from_renderer(
            self._renderer, shading_tolerance_dn=shading_tolerance_dn
        )
        return clone

    def reference_frame(self) -> TactileFrame:
        """The no-contact frame (seq 0)."""
        return self.render(None, seq=0)

    def render(
        self, patch: ContactPatch | None, *, time_s: float = 0.0, seq: int = 0, with_truth: bool = True
    ) -> TactileFrame:
        """One frame of ``patch`` (``None``: no contact) at sequence number ``seq``."""
        synthetic = self._renderer.render(patch, time_s=time_s, seq=seq, with_truth=with_truth)
        if self._bank is None:
            return synthetic
        return self._compose(synthetic, patch, seq)

    # ------------------------------------------------------------------ the profile's frames
    def _init_profile(self) -> None:
        assert self.profile is not None and self._bank is not None
        h, w = self.frame_shape
        self._frames = self._bank.groups[self.recording % len(self._bank.groups)]
        self._clean = self._renderer.reference_frame().image.astype(np.float32)
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        self._xs, self._ys = xs, ys
        x0, y0, px, py = self._renderer.marker_grid_origin_px
        # fractional marker-grid coordinates of every output pixel (for the dense field)
        self._grid_map_x = (xs - np.float32(x0)) / np.float32(px)
        self._grid_map_y = (ys - np.float32(y0)) / np.float32(py)
        self._gain = np.asarray(self.profile.shading_gain, dtype=np.float32)
        self._dark = np.asarray(self.profile.darkening_dn, dtype=np.float32)
        self._press = np.asarray(self.profile.press_darkening_dn_per_mm, dtype=np.float32)

    def _background(self, seq: int) -> NDArray[np.uint8]:
        assert self._bank is not None
        return self._bank.frames[self._frames[seq % len(self._frames)]]

    def _compose(self, synthetic: TactileFrame, patch: ContactPatch | None, seq: int) -> TactileFrame:
        assert self.profile is not None
        background = self._background(seq)
        profile = self.profile
        touching = self._renderer.dents(patch)
        darkens = bool(np.any(self._dark != 0.0))
        cover = self.cover(patch) if darkens else 0.0  # 0 unless the patch dents or is near
        if patch is None or not (touching or cover > 0.0):
            return dataclasses.replace(synthetic, image=background.copy())
        if touching:
            field = self._renderer.marker_field_px(patch) * np.float32(profile.marker_gain)
            dense = cv2.remap(
                field, self._grid_map_x, self._grid_map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
            warped = cv2.remap(
                background,
                self._xs - dense[..., 0],
                self._ys - dense[..., 1],
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REFLECT101,
            ).astype(np.float32)
            shading = synthetic.image.astype(np.float32) - self._clean
            warped += shading * self._gain
        else:
            # an object just off the gel (a near patch): no dent, no marker motion, only its cover
            warped = background.astype(np.float32)
        if cover > 0.0:
            seen = np.float32(1.0) - np.asarray(patch.surface.reflectance_rgb, dtype=np.float32)
            warped -= self._dark * seen * np.float32(cover)
        if touching and np.any(self._press != 0.0):
            warped += self._renderer.dent_map_mm(patch)[..., None] * self._press
        image = np.clip(warped + np.float32(0.5), 0.0, 255.0).astype(np.uint8)
        if profile.jpeg_quality > 0:
            ok, data = cv2.imencode(
                ".jpg",
                cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, profile.jpeg_quality],
            )
            decoded = cv2.imdecode(data, cv2.IMREAD_COLOR) if ok else None
            if decoded is not None:
                image = cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB)
        truth = synthetic.truth
        if truth is not None and profile.marker_gain != 1.0:
            moved = truth.marker_ref_px + (truth.marker_px - truth.marker_ref_px) * np.float32(
                profile.marker_gain
            )
            truth = dataclasses.replace(truth, marker_px=moved.astype(truth.marker_px.dtype))
        return dataclasses.replace(synthetic, image=image, truth=truth)

    def cover(self, patch: ContactPatch | None) -> float:
        """How much of the view the object covers, 0..1: the fraction of the view over which it
        lies within ``darkening_gap_mm`` of the gel (:meth:`GelSightRenderer.covered_fraction`),
        over ``darkening_cover_fraction``, at most 1 (the profile's darkening scales with it; 0
        without a profile or a contact)."""
        if self.profile is None:
            return 0.0
        covered = self._renderer.covered_fraction(patch, self.profile.darkening_gap_mm)
        return min(covered / self.profile.darkening_cover_fraction, 1.0)


def pad_gel(renderer: object) -> GelSpec:
    """The gel pad the contact mechanics must use with ``renderer``: a :class:`SimulatedGelSight`'s
    own (its profile's, domed where measured); the default flat XP-565 layer for anything else
    (a bare synthetic renderer, or none). The world and the collection rigs default to it, so a
    profiled sensor always brings its pad with it."""
    return renderer.gel if isinstance(renderer, SimulatedGelSight) else GelSpec()
