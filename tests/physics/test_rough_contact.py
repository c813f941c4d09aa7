"""The gel's contact with a textured surface: Westergaard's sinusoid closed forms, and the depth
of texture the renderer's textures hold at a contact fraction (their own quantile)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from letac.errors import ConfigError
from letac.physics.rough_contact import full_contact_pressure, texture_contact_fraction
from letac.tactile.render.shapes import texture_fill_mm, texture_patch_mm
from letac.types import SurfaceKind, SurfaceSpec


def test_full_contact_pressure_and_fraction_closed_forms() -> None:
    """p* = pi E* sqrt(2) A_rms / lambda; phi = (2 / pi) asin(sqrt(p / p*)): 0 at no pressure,
    1/2 at p* / 2, 1 from p* on; rising in between."""
    full = full_contact_pressure(0.1, 2.5, 1.28)
    assert full == pytest.approx(math.pi * 1.28 * math.sqrt(2.0) * 0.1 / 2.5)
    assert texture_contact_fraction(0.0, full) == 0.0
    assert texture_contact_fraction(0.5 * full, full) == pytest.approx(0.5)
    assert texture_contact_fraction(full, full) == pytest.approx(1.0)
    assert texture_contact_fraction(3.0 * full, full) == pytest.approx(1.0)
    fractions = [texture_contact_fraction(p, full) for p in np.linspace(0.0, full, 9)]
    assert all(a < b for a, b in itertools.pairwise(fractions))
    with pytest.raises(ConfigError, match="wavelength_mm"):
        full_contact_pressure(0.1, 0.0, 1.0)


def test_the_fill_holds_that_share_of_the_texture() -> None:
    """At a contact fraction q the fill is the depth behind the peaks that q of the rendered
    texture lies within (up to the grid's sampling), at most the texture's mean depth (about 4
    RMS heights: its mean plane at the approach); no texture, or no contact, fills nothing."""
    spec = SurfaceSpec(SurfaceKind.FLAT, texture_amplitude_mm=0.1, texture_wavelength_mm=2.5, texture_seed=14)
    pitch = 0.13
    depth = texture_patch_mm(spec, pitch, (0.0, 0.0), (400, 400))
    for q in (0.05, 0.2, 0.4):
        fill = texture_fill_mm(spec, pitch, q)
        assert float(np.mean(depth <= fill)) == pytest.approx(q, abs=0.03)
    mean = texture_fill_mm(spec, pitch, 1.0)
    assert mean == pytest.approx(float(depth.mean()), rel=0.02)
    assert 3.0 * 0.1 < mean < 5.0 * 0.1
    assert texture_fill_mm(spec, pitch, 0.0) == 0.0
    smooth = SurfaceSpec(SurfaceKind.FLAT)
    assert texture_fill_mm(smooth, pitch, 0.5) == 0.0
