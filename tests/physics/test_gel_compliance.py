"""The gel layer's compliance and the gel's share of an overlap, against independent references:
the plane-strain Navier equations integrated numerically, the three closed-form limits, and the
contact law that hands the constants to the renderer."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.fft
from scipy.integrate import solve_ivp

from letac.errors import ConfigError
from letac.physics.contact import ContactLaw, GelSpec
from letac.physics.gel_compliance import gel_share_spectrum, layer_compliance_factor
from letac.physics.objects import load_catalogue
from letac.types import ContactCompliance


def _navier_layer_compliance(k: float, h: float, modulus: float, nu: float) -> float:
    """Surface displacement per unit pressure p cos(kx) of a plane-strain layer 0 < y < h,
    bonded at y = 0 and loaded on a frictionless top, from the Navier equations integrated
    numerically (u = U(y) sin kx, v = V(y) cos kx; shooting from the bonded base)."""
    mu = modulus / (2.0 * (1.0 + nu))
    lam = modulus * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    def rhs(_y: float, s: np.ndarray) -> np.ndarray:
        u, du, v, dv = s
        ddu = ((lam + 2.0 * mu) * k * k * u + (lam + mu) * k * dv) / mu
        ddv = (mu * k * k * v - (lam + mu) * k * du) / (lam + 2.0 * mu)
        return np.array([du, ddu, dv, ddv])

    tops = []
    for start in ([0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]):  # U(0) = V(0) = 0
        sol = solve_ivp(rhs, (0.0, h), start, rtol=1e-11, atol=1e-13, method="DOP853")
        tops.append(sol.y[:, -1])
    # top: sigma_yy = lam k U + (lam + 2 mu) V' = -p (p = 1), sigma_xy ~ U' - k V = 0
    a = np.array([[lam * k * t[0] + (lam + 2.0 * mu) * t[3], t[1] - k * t[2]] for t in tops]).T
    weights = np.linalg.solve(a, np.array([-1.0, 0.0]))
    v_top = weights[0] * tops[0][2] + weights[1] * tops[1][2]
    return float(-v_top)


@pytest.mark.parametrize("nu", [0.3, 0.49])
@pytest.mark.parametrize("kh", [0.05, 0.3, 1.0, 2.5])
def test_the_layer_factor_is_the_navier_solution(kh: float, nu: float) -> None:
    modulus, h = 0.9942, 2.5
    k = kh / h
    half_space = 2.0 * (1.0 - nu * nu) / (modulus * k)
    closed = half_space * float(layer_compliance_factor(np.array([kh]), nu)[0])
    assert closed == pytest.approx(_navier_layer_compliance(k, h, modulus, nu), rel=1e-6)


def test_the_layer_factor_has_its_three_limits() -> None:
    """A thick layer is a half-space; a thin compressible one a uniaxial-strain (Winkler) bed; a
    thin incompressible one the squeeze film of a layer free to slide at its top, h^3 k^2 / (3 G)."""
    e, h = 1.0, 2.0
    assert float(layer_compliance_factor(np.array([40.0]), 0.49)[0]) == 1.0
    assert float(layer_compliance_factor(np.array([12.0]), 0.3)[0]) == pytest.approx(1.0, abs=1e-7)
    nu, kh = 0.3, 1e-3
    k = kh / h
    winkler = h * (1.0 + nu) * (1.0 - 2.0 * nu) / (e * (1.0 - nu))
    compliance = 2.0 * (1.0 - nu * nu) / (e * k) * float(layer_compliance_factor(np.array([kh]), nu)[0])
    assert compliance == pytest.approx(winkler, rel=1e-3)
    nu, kh = 0.5 - 1e-9, 1e-2
    k = kh / h
    shear = e / (2.0 * (1.0 + nu))
    compliance = 2.0 * (1.0 - nu * nu) / (e * k) * float(layer_compliance_factor(np.array([kh]), nu)[0])
    assert compliance == pytest.approx(h**3 * k * k / (3.0 * shear), rel=1e-3)
    with pytest.raises(ConfigError, match="poisson_ratio"):
        layer_compliance_factor(np.array([1.0]), 0.5)


def _compliance(object_modulus_mpa: float, thickness_mm: float = 2.5) -> ContactCompliance:
    return ContactCompliance(
        gel_modulus_mpa=0.9942,
        gel_poisson_ratio=0.49,
        gel_thickness_mm=thickness_mm,
        object_modulus_mpa=object_modulus_mpa,
    )


def test_the_share_is_the_compliance_ratio() -> None:
    """A rigid object leaves the gel the whole overlap; a compliant one none of its uniform part
    (k = 0) and, over wavelengths much shorter than the layer, the half-spaces' split
    E'_o / (E'_g + E'_o); in between the share grows with k (the layer stiffens slow changes)."""
    shape, pitch = (64, 64), 0.05
    assert np.array_equal(gel_share_spectrum(_compliance(math.inf), shape, pitch), np.ones((64, 33)))
    e_g = 0.9942 / (1.0 - 0.49**2)
    e_o = 2.0
    share = gel_share_spectrum(_compliance(e_o, thickness_mm=50.0), shape, pitch)
    assert share[0, 0] == share[0, 1]  # the grid's longest wavelength: rows and cols are equal
    assert share[0, 32] == pytest.approx(e_o / (e_g + e_o), rel=1e-9)  # k h = 3140
    # over a 32 mm grid: from k h = 0.49 (the layer far stiffer than the object) up
    along = gel_share_spectrum(_compliance(e_o), shape, 0.5)[0, 1:]
    assert np.all(np.diff(along) >= 0.0) and 0.0 < along[0] < 0.15
    assert along[-1] == pytest.approx(e_o / (e_g + e_o), rel=1e-6)


def test_the_dent_conserves_the_gel_volume_under_a_compliant_object() -> None:
    """Filtering a disc of overlap by the share of a compliant object keeps of its volume only
    the share of the grid's longest wavelength, under 12 %: the rest of the gel it presses
    in rises round it (the volume kept to round-off)."""
    n, pitch = 128, 0.1
    y, x = np.mgrid[0:n, 0:n] * pitch
    overlap = np.maximum(0.3 - ((x - 6.4) ** 2 + (y - 6.4) ** 2) / 90.0, 0.0) * (
        np.hypot(x - 6.4, y - 6.4) < 4.0
    )
    share = gel_share_spectrum(_compliance(1.3), (2 * n, 2 * n), pitch)
    dent = scipy.fft.irfft2(scipy.fft.rfft2(overlap, s=(2 * n, 2 * n)) * share, s=(2 * n, 2 * n))
    assert dent.sum() == pytest.approx(share[0, 0] * overlap.sum(), rel=1e-9)
    assert share[0, 0] < 0.12
    assert dent.min() < -0.01 and 0.0 < dent.max() < overlap.max()


def test_the_law_hands_the_renderer_its_constants_on_an_incompressible_pad() -> None:
    objects = load_catalogue()
    pad = GelSpec(layer="incompressible", dome_radius_mm=45.0)
    soft = ContactLaw(objects["gel_block"], pad).compliance
    assert soft is not None
    assert soft.object_modulus_mpa == pytest.approx(objects["gel_block"].reduced_modulus_mpa)
    assert (soft.gel_modulus_mpa, soft.gel_poisson_ratio, soft.gel_thickness_mm) == (
        pad.modulus_mpa,
        pad.poisson_ratio,
        pad.thickness_mm,
    )
    stiff = ContactLaw(objects["rigid_block"], pad).compliance
    assert stiff is not None and stiff.object_modulus_mpa == objects["rigid_block"].reduced_modulus_mpa
    # the 3D print (2.4 GPa) leaves the gel at least 98 % of every wavelength of the view
    assert gel_share_spectrum(stiff, (2 * 112, 2 * 140), 0.133).min() > 0.98
    assert ContactLaw(objects["gel_block"], GelSpec()).compliance is None
    with pytest.raises(ValueError, match="object_modulus_mpa"):
        _compliance(0.0)
