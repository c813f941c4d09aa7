"""How the gel pad and the object share a contact's overlap, wavelength by wavelength.

:class:`letac.physics.contact.ContactLaw` gives the contact's scalars in closed form, among them
the gel's share of the approach, d_g / delta (springs in series). That one number is right for a
rigid object (the gel takes its whole shape) and for a soft object on a Winkler bed, but not on
the authors' pad, a thin, nearly incompressible gel layer bonded to a rigid backing: such a layer
is stiff against pressure that varies slowly over the pad (its material has to flow out sideways)
and as soft as a half-space against pressure that varies over less than its thickness. So under a
soft block it takes a small part of the block's broad shape (the dome the face flattens) and a
larger part of its sharp features (the face's edges, texture). The authors' frames show a plain
interior and the face's rim under their gel and soft-rubber blocks, and the dome's ramp across
the whole contact under the 3D print and hard rubber (docs/sensor.md).

Both surfaces are linear elastic; per spatial frequency k (rad/mm) each displaces by its
compliance times the pressure, and in contact the two displacements add up to the overlap. So
the gel's part of an overlap component of frequency k is

    s(k) = C_g(k) / (C_g(k) + C_o(k)),

with the normal surface compliances (mm/MPa):

* the object, an elastic half-space of plane-strain modulus E'_o: C_o = 2 / (E'_o k) (Johnson,
  Contact Mechanics, 1985, sec. 13.2), 0 for a rigid object (then s = 1: the gel takes the
  overlap); the object's compression through its width moves its face and stays the contact
  law's;
* the gel, an elastic layer of thickness h bonded to a rigid base with a frictionless surface:
  C_g = 2 (1 - nu_g^2) / (E_g k) K(kh), with kappa = 3 - 4 nu_g and

      K(t) = (2 kappa sinh 2t - 4t) / (2 kappa cosh 2t + 4 t^2 + 1 + kappa^2),

  the plane-strain Navier equations' solution for a layer with a bonded base and a normally
  loaded, frictionless surface (tested against them integrated numerically, and against its
  limits: K -> 1, the half-space, for kh >> 1; for kh << 1 the uniaxial-strain bed
  h (1 + nu)(1 - 2 nu) / (E (1 - nu)) of a compressible layer and the squeeze-film limit
  h^3 k^2 / (3 G) of an incompressible one).

The renderer (``letac.tactile.render.gel_field``) filters the geometric overlap at the law's
approach by s(k) (zero-padded FFT): a linearisation that takes the overlap as the contact, as
the rest of the renderer does; the law keeps owning where the contact is and how deep it goes
in total, this module only how that overlap divides between the two surfaces. s(0) is 0 for a
compliant object (a uniform approach is all the object's, the half-space being infinitely
compliant at k -> 0) and 1 for a rigid one: the filtered dent keeps the layer's volume, the gel
a soft block displaces rising round its face. The renderer's grid, twice the footprint, resolves
no wavelength longer than itself; it gives its uniform part the share of the longest one it
does (for a soft block 5-10 % of its overlap's volume, for the 3D print 0.99: an object
that stiff rises round the contact only beyond the view).

Symbol table (symbol -> code name -> unit):

=================  ===========================  ==========================================
symbol             code name                    unit
=================  ===========================  ==========================================
k                  (wavenumber)                 rad/mm
s(k)               ``gel_share_spectrum``       -, the gel's part of the overlap at k
C_g, C_o           (compliances)                mm/MPa
K(kh)              ``layer_compliance_factor``  -, the layer's compliance over the half-space's
E_g, nu_g          ``gel_modulus_mpa``,         MPa, -
                   ``gel_poisson_ratio``
h                  ``gel_thickness_mm``         mm
E'_o               ``object_modulus_mpa``       MPa, the object's E / (1 - nu^2) (inf: rigid)
=================  ===========================  ==========================================
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.types import ContactCompliance

__all__ = ["gel_share_spectrum", "layer_compliance_factor"]

FloatArray = NDArray[np.float64]

#: Beyond this kh the layer's factor is 1 to double precision (e^-40), and sinh would overflow.
_LARGE_KH = 20.0


def layer_compliance_factor(kh: NDArray[np.floating], poisson_ratio: float) -> FloatArray:
    """K(kh) (module docstring): the normal compliance of an elastic layer bonded to a rigid
    base, loaded on its frictionless surface by pressure of wavenumber k, over the half-space's
    2 (1 - nu^2) / (E k); ``kh`` >= 0."""
    require(0.0 <= poisson_ratio < 0.5, f"poisson_ratio must be in [0, 0.5), got {poisson_ratio}")
    kappa = 3.0 - 4.0 * poisson_ratio
    t = np.minimum(np.asarray(kh, dtype=np.float64), _LARGE_KH)
    factor = (2.0 * kappa * np.sinh(2.0 * t) - 4.0 * t) / (
        2.0 * kappa * np.cosh(2.0 * t) + 4.0 * t * t + 1.0 + kappa * kappa
    )
    return np.asarray(np.where(t >= _LARGE_KH, 1.0, factor))


def gel_share_spectrum(compliance: ContactCompliance, shape: tuple[int, int], pitch_mm: float) -> FloatArray:
    """s(k) on the real-FFT frequency grid (``numpy.fft.rfft2`` layout) of a ``shape`` grid of
    ``pitch_mm`` cells: the gel's part of each frequency of an overlap (module docstring). The
    grid resolves no wavelength longer than itself, so its uniform part (k = 0) gets the share
    of the longest one it resolves."""
    require(pitch_mm > 0.0, f"pitch_mm must be > 0, got {pitch_mm}")
    rows, cols = shape
    ky = np.fft.fftfreq(rows, pitch_mm) * (2.0 * math.pi)
    kx = np.fft.rfftfreq(cols, pitch_mm) * (2.0 * math.pi)
    k = np.hypot(ky[:, None], kx[None, :])
    if math.isinf(compliance.object_modulus_mpa):
        return np.ones_like(k)
    k[0, 0] = min(k[0, 1] if cols > 1 else math.inf, k[1, 0] if rows > 1 else math.inf)
    nu = compliance.gel_poisson_ratio
    factor = layer_compliance_factor(k * compliance.gel_thickness_mm, nu)
    # C_g / (C_g + C_o) with the common 2 / k taken out
    gel = (1.0 - nu * nu) / compliance.gel_modulus_mpa * factor
    return np.asarray(gel / (gel + 1.0 / compliance.object_modulus_mpa))
