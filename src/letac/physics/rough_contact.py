"""How much of an object's surface texture a soft gel touches under a mean contact pressure.

A textured surface pressed on the gel touches first at its highest asperities; as the pressure
grows the gel flows into the valleys until, at a pressure p*, it follows the whole texture. For
a sinusoidal surface of amplitude A and wavelength lambda on an elastic half-space of combined
plane-strain modulus E* (Westergaard 1939; Johnson, Contact Mechanics, 1985, sec. 13.2), contact
is complete from

    p* = pi E* A / lambda,

and below it covers the fraction

    phi(p) = (2 / pi) asin(sqrt(p / p*))

of each wavelength. A random texture of RMS height A_rms enters as the sinusoid's amplitude
sqrt(2) A_rms. The renderer (``letac.tactile.render.gel_field``) lays its textures behind their
highest asperity (``letac.tactile.render.shapes``: the peaks on the base surface, the valleys
behind it), so that a light press touches the peaks only, and moves the contact in front of the
peaks' plane by the depth that holds the share phi of the texture
(``letac.tactile.render.shapes.texture_fill_mm``), the mean pressure being the normal force over
the smooth surface's contact area.

Symbol table (symbol -> code name -> unit):

=============  ===========================  ==========================================
symbol         code name                    unit
=============  ===========================  ==========================================
p              ``mean_pressure_mpa``        MPa, normal force over the smooth contact area
p*             ``full_contact_pressure``    MPa, where the gel follows the whole texture
A_rms          ``amplitude_rms_mm``         mm, the texture's RMS height
lambda         ``wavelength_mm``            mm
E*             ``combined_modulus_mpa``     MPa, 1 / (1 / E'_g + 1 / E'_o)
phi            ``texture_contact_fraction`` -, the texture's share in contact
=============  ===========================  ==========================================
"""

from __future__ import annotations

import math

from letac.config import require

__all__ = ["full_contact_pressure", "texture_contact_fraction"]


def full_contact_pressure(
    amplitude_rms_mm: float, wavelength_mm: float, combined_modulus_mpa: float
) -> float:
    """p* (MPa): the mean pressure at which the gel follows the whole texture, pi E* A / lambda
    with the sinusoid's amplitude A = sqrt(2) A_rms (module docstring)."""
    require(amplitude_rms_mm >= 0.0, f"amplitude_rms_mm must be >= 0, got {amplitude_rms_mm}")
    require(wavelength_mm > 0.0, f"wavelength_mm must be > 0, got {wavelength_mm}")
    require(combined_modulus_mpa > 0.0, f"combined_modulus_mpa must be > 0, got {combined_modulus_mpa}")
    return math.pi * combined_modulus_mpa * math.sqrt(2.0) * amplitude_rms_mm / wavelength_mm


def texture_contact_fraction(mean_pressure_mpa: float, full_pressure_mpa: float) -> float:
    """phi = (2 / pi) asin(sqrt(p / p*)): 0 without pressure, 1 from p >= p* on (and for a
    texture that needs no pressure, p* <= 0)."""
    if full_pressure_mpa <= 0.0:
        return 1.0
    ratio = min(max(mean_pressure_mpa, 0.0) / full_pressure_mpa, 1.0)
    return 2.0 / math.pi * math.asin(math.sqrt(ratio))
