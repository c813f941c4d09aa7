"""Marker dots stamped onto the renderer's padded canvases (1/8 px sub-pixel phases).

A dot is a pre-drawn weight patch w (``optics.marker_stamp_table``, S x S pixels around
its anchor pixel, one patch per sub-pixel phase) that blends the gel towards the marker colour:
new = old (1 - a w) + (a w m + 0.5), truncated to uint8, with a the darkness and m the marker
RGB. Two ways to write it, with the same result wherever dots do not overlap:

* **squares** (fast): every dot's whole S x S square is read, blended and written back as one
  block of a strided window view of the canvas. Outside the dot's disc w = 0, and
  trunc(old + 0.5) = old, so those pixels keep the source's value; that is right as long as no
  other dot lies in the square. Used while every dot's anchor lies within ``half_slack`` pixels
  (Chebyshev) of its reference anchor: reference anchors are at least ``S + 2 half_slack``
  apart, so no two squares overlap.
* **support pixels** (any layout): only the pixels some phase darkens, by flat index. Used when
  dots are displaced so far that squares could overlap (then the dot written last wins there).

Symbol table (symbol -> code name -> unit):

=================  ===========================  ==========================================
symbol             code name                    unit
=================  ===========================  ==========================================
S                  ``side``                     px, stamp square side (2 half + 1)
w                  ``stamps``                   -, dot weight per pixel and phase
a                  ``darkness``                 -, weight at the dot core
m                  ``marker_rgb``               DN, marker colour
e                  ``eighths``                  1/8 px, dot centres on the padded canvas (x, y)
A = e >> 3         anchor                       px, the dot's anchor pixel (x, y)
D                  ``shift``                    px, largest |A - A_ref| (Chebyshev) of a layout
=================  ===========================  ==========================================
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["DotStamper"]

_PHASE_BITS = 3
_PHASES = 1 << _PHASE_BITS


class DotStamper:
    """Draws and erases marker dots on padded uint8 RGB canvases of one shape.

    ``stamps``: (P, P, S, S) weights per phase (py, px) with P = 8; ``padded_shape``: (height,
    width) of the canvases; ``ref_eighths``: (K, 2) reference dot centres in eighths of a pixel,
    clamped so that every square lies inside the canvas (the renderer's ``_eighths``).
    """

    def __init__(
        self,
        stamps: NDArray[np.float32],
        darkness: float,
        marker_rgb: tuple[float, float, float],
        padded_shape: tuple[int, int],
        ref_eighths: NDArray[np.int64],
    ) -> None:
        phases, _, side, _ = stamps.shape
        if phases != _PHASES:
            raise ValueError(f"the stamp table must have {_PHASES} phases per axis, got {phases}")
        self.side = int(side)
        self.half = self.side // 2
        self._height, self._width = padded_shape
        self._corner = self.half * self._width + self.half  # anchor pixel - square's top-left
        weights = stamps.reshape(phases * phases, side, side)
        weights3 = np.repeat(weights[..., None], 3, axis=3).reshape(phases * phases, side, side * 3)
        strength = (weights3 * np.float32(darkness)).astype(np.float32)
        rgb = np.tile(np.asarray(marker_rgb, dtype=np.float32), side)
        #: per phase, over the square: new = old x keep + ink (then truncated)
        keep_sq = np.float32(1.0) - strength
        ink_sq = strength * rgb + np.float32(0.5)
        self._keep_sq = np.ascontiguousarray(keep_sq)
        self._ink_sq = np.ascontiguousarray(ink_sq)
        # the same numbers on the support pixels only, by flat (pixel x 3 + channel) offset
        support = weights.max(axis=0) > 0.0
        offsets = np.arange(side, dtype=np.int64) - self.half
        pixel = (offsets[:, None] * self._width + offsets[None, :])[support]
        self._support_index3 = (pixel[:, None] * 3 + np.arange(3)[None, :]).reshape(-1)
        support3 = np.repeat(support[..., None], 3, axis=2).reshape(side, side * 3)
        self._keep_support = np.ascontiguousarray(keep_sq[:, support3])
        self._ink_support = np.ascontiguousarray(ink_sq[:, support3])
        self._ref_anchor = ref_eighths >> _PHASE_BITS
        k = self._ref_anchor.shape[0]
        if k < 2:
            self.half_slack = self._height + self._width  # one dot never overlaps another
        else:
            gap = np.abs(self._ref_anchor[:, None, :] - self._ref_anchor[None, :, :]).max(axis=2)
            gap[np.arange(k), np.arange(k)] = np.iinfo(np.int64).max
            self.half_slack = int((int(gap.min()) - self.side) // 2)

    # ------------------------------------------------------------------ layout
    def shift(self, eighths: NDArray[np.int64]) -> int:
        """D: the largest anchor displacement (px, Chebyshev) of a layout from the reference."""
        return int(np.abs((eighths >> _PHASE_BITS) - self._ref_anchor).max())

    def squares_safe(self, *shifts: int) -> bool:
        """Whether layouts with these shifts (the one drawn, the one to draw) can use squares."""
        return max(shifts) <= self.half_slack

    def squares(self, canvas: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Window view (n, S, 3 S) of a C-contiguous padded canvas: [y W + x] is the square whose
        top-left pixel is (x, y); writeable when the canvas is."""
        row = 3 * self._width
        n = (self._height - self.side) * self._width + self._width - self.side + 1
        return np.ndarray((n, self.side, 3 * self.side), dtype=np.uint8, buffer=canvas, strides=(3, row, 1))

    # ------------------------------------------------------------------ drawing
    def stamp(
        self,
        dst: NDArray[np.uint8],
        src: NDArray[np.uint8],
        eighths: NDArray[np.int64],
        *,
        squares: bool,
        erase: bool = False,
        views: tuple[NDArray[np.uint8], NDArray[np.uint8]] | None = None,
    ) -> None:
        """Draw the dots at ``eighths`` (n, 2) over ``src`` into ``dst`` (padded canvases; may
        be the same array), or with ``erase`` copy ``src`` over them (their pixels then show the
        gel without those dots). ``squares``: the fast way, only for a safe layout
        (:meth:`squares_safe`); ``views``: the window views (:meth:`squares`) of ``dst`` and
        ``src``, when cached."""
        if eighths.shape[0] == 0:
            return
        whole = eighths >> _PHASE_BITS
        phase = None
        if not erase:
            frac = eighths & (_PHASES - 1)
            phase = frac[:, 1] * _PHASES + frac[:, 0]
        if squares:
            top = whole[:, 1] * self._width + whole[:, 0] - self._corner
            dst_sq, src_sq = views if views is not None else (self.squares(dst), self.squares(src))
            if phase is None:
                dst_sq[top] = src_sq[top]
                return
            new = src_sq[top].astype(np.float32)
            new *= self._keep_sq[phase]
            new += self._ink_sq[phase]
            dst_sq[top] = new.astype(np.uint8)
            return
        rows = self._rows(whole)
        if phase is None:
            dst.reshape(-1)[rows] = src.reshape(-1).take(rows)
            return
        new = src.reshape(-1).take(rows).astype(np.float32)
        new *= self._keep_support[phase]
        new += self._ink_support[phase]
        dst.reshape(-1)[rows] = new.astype(np.uint8)

    def _rows(self, whole: NDArray[np.int64]) -> NDArray[np.int64]:
        """Flat (pixel x 3 + channel) indices of the support pixels of dots anchored at
        ``whole`` (n, 2) px, (n, support x 3)."""
        anchor = whole[:, 1] * self._width + whole[:, 0]
        return (anchor * 3)[:, None] + self._support_index3
