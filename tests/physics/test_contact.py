"""Contact mechanics: closed forms, monotonicity, series split, the soft-vs-rigid patch shapes."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from letac.physics.contact import ContactLaw, GelSpec, mindlin_gel_shear
from letac.physics.objects import ObjectSpec, load_catalogue
from letac.types import SurfaceKind, SurfaceSpec


def _sphere(modulus_mpa: float, radius_mm: float = 20.0) -> ObjectSpec:
    return ObjectSpec(
        name="ball",
        width_mm=2 * radius_mm,
        surface=SurfaceSpec(SurfaceKind.SPHERE, radius_mm=radius_mm),
        mass_kg=0.05,
        elastic_modulus_mpa=modulus_mpa,
        mu_gel=0.5,
        mu_dummy=0.4,
    )


@pytest.mark.parametrize("name", sorted(load_catalogue()))
def test_no_force_without_contact_and_force_monotone_in_squeeze(name: str) -> None:
    law = ContactLaw(load_catalogue()[name])
    assert law.force_at(0.0) == 0.0
    assert law.force_at(-1.0) == 0.0
    squeeze = np.linspace(1e-4, 0.95 * law.max_squeeze_mm, 400)
    force = np.array([law.force_at(float(s)) for s in squeeze])
    assert np.all(np.diff(force) > 0.0)
    # the inverse really is the inverse
    for f in (0.1, 1.0, 5.0, 20.0, 60.0):
        assert law.force_at(law.squeeze_at(f)) == pytest.approx(f, rel=1e-6)


def test_rigid_sphere_small_load_follows_hertz_half_space() -> None:
    gel = GelSpec()
    law = ContactLaw(_sphere(1e6), gel)
    f = 1e-5
    hertz = (3 * f / (4 * gel.reduced_modulus_mpa * math.sqrt(20.0))) ** (2 / 3)
    p = law.point_at_force(f)
    assert p.gel_depth_mm == pytest.approx(hertz, rel=0.03)
    assert p.conformity < 1e-3


def test_flat_face_presses_the_gel_like_a_winkler_layer() -> None:
    gel = GelSpec()
    obj = ObjectSpec(
        name="slab",
        width_mm=10.0,
        surface=SurfaceSpec(SurfaceKind.FLAT, size_mm=(8.0, 6.0)),
        mass_kg=0.01,
        elastic_modulus_mpa=5.0,
        mu_gel=0.5,
        mu_dummy=0.5,
        compressible_fraction=1.0,
    )
    law = ContactLaw(obj, gel)
    f = 2.0
    p = law.point_at_force(f)
    area = 8.0 * 6.0
    assert p.gel_depth_mm == pytest.approx(f * gel.thickness_mm / (gel.reduced_modulus_mpa * area), rel=1e-3)
    # object compression (uniaxial through its width), before densification matters
    d = f * 10.0 / (5.0 * area)
    assert p.object_compression_mm == pytest.approx(10.0 * (1 - math.exp(-d / 10.0)), rel=2e-3)


def test_series_split_softer_objects_conform_more() -> None:
    conformity = [
        ContactLaw(_sphere(e)).point_at_force(5.0).conformity for e in (1000.0, 10.0, 1.0, 0.3, 0.05)
    ]
    assert all(b > a for a, b in itertools.pairwise(conformity))
    assert conformity[0] < 0.05 and conformity[-1] > 0.9


@pytest.mark.parametrize("force_n", [3.0, 10.0, 30.0])
def test_soft_objects_wide_shallow_rigid_sharp_deep_at_equal_force(force_n: float) -> None:
    rigid = ContactLaw(_sphere(2000.0)).point_at_force(force_n)
    soft = ContactLaw(_sphere(0.1)).point_at_force(force_n)
    assert soft.contact_radius_mm > 1.5 * rigid.contact_radius_mm
    assert soft.gel_depth_mm < 0.5 * rigid.gel_depth_mm
    # slope scale of the dent (what a GelSight pixel sees)
    assert soft.gel_depth_mm / soft.contact_radius_mm < 0.2 * rigid.gel_depth_mm / rigid.contact_radius_mm
    cat = load_catalogue()
    sharp = [ContactLaw(cat[n]).point_at_force(force_n) for n in ("egg", "screwdriver")]
    wide = [ContactLaw(cat[n]).point_at_force(force_n) for n in ("bagel", "tomato")]
    for w in wide:
        for s in sharp:
            assert w.gel_depth_mm / w.contact_radius_mm < s.gel_depth_mm / s.contact_radius_mm


def test_gel_depth_bounded_by_the_layer() -> None:
    # a thin layer cannot be dented through: the rigid-backing limit keeps the depth finite and small
    law = ContactLaw(_sphere(1e5))
    assert law.point_at_force(80.0).gel_depth_mm < GelSpec().thickness_mm


def test_mindlin_partial_slip_closed_form() -> None:
    cap, s_max = 4.0, 0.6
    assert mindlin_gel_shear(0.0, cap, s_max) == (1.0, 0.0)
    stick, disp = mindlin_gel_shear(cap, cap, s_max)
    assert stick == 0.0 and disp == pytest.approx(s_max)
    loads = np.linspace(0, cap, 50)
    pairs = [mindlin_gel_shear(float(t), cap, s_max) for t in loads]
    sticks = np.array([p[0] for p in pairs])
    disps = np.array([p[1] for p in pairs])
    assert np.all(np.diff(sticks) < 0) and np.all(np.diff(disps) > 0)
    # initial compliance ds/dT = (2/3) s_max / cap  (= 1 / (8 G* a) with s_max = 3 cap / (16 G* a))
    eps = 1e-7
    slope = (mindlin_gel_shear(eps, cap, s_max)[1]) / eps
    assert slope == pytest.approx(2 / 3 * s_max / cap, rel=1e-4)
    # c/a = (1 - T/cap)^(1/3)
    assert mindlin_gel_shear(0.5 * cap, cap, s_max)[0] == pytest.approx(0.5 ** (1 / 3))


def test_curve_objects_follow_their_curve_at_small_compression() -> None:
    box = load_catalogue()["box_of_beads"]
    law = ContactLaw(replace(box, compressible_fraction=1.0))
    p = law.point_at_force(7.0)
    # the curve says 2 mm at 7 N; densification d_max (1 - exp(-d / d_max)) shaves a little
    d_max = box.width_mm
    assert p.object_compression_mm == pytest.approx(d_max * (1 - math.exp(-2.0 / d_max)), rel=5e-3)


@pytest.mark.parametrize("name", ["cracker", "egg", "bagel", "rigid_block"])
def test_structural_compliance_adds_in_series_and_leaves_the_sensor_side_alone(name: str) -> None:
    obj = load_catalogue()[name]
    bare = ContactLaw(obj)
    c_s = 0.25
    soft = ContactLaw(obj, structural_compliance_mm_per_n=c_s)
    for force_n in (0.5, 2.0, 8.0, 30.0):
        # springs in series: the approaches add, the fingers' part is c_s F
        assert soft.squeeze_at(force_n) == pytest.approx(bare.squeeze_at(force_n) + c_s * force_n, rel=1e-6)
        p_bare, p_soft = bare.point_at_force(force_n), soft.point_at_force(force_n)
        assert p_soft.sensor_squeeze_mm == pytest.approx(p_bare.sensor_squeeze_mm, rel=1e-9)
        assert p_soft.gel_depth_mm == pytest.approx(p_bare.gel_depth_mm, rel=1e-9)
        assert p_soft.contact_radius_mm == pytest.approx(p_bare.contact_radius_mm, rel=1e-9)
    # the series stiffness never exceeds the structure's own 1 / c_s
    squeeze = np.linspace(0.01, 10.0, 200)
    force = np.array([soft.force_at(float(s)) for s in squeeze])
    assert np.all(np.diff(force) / np.diff(squeeze) <= 1.0 / c_s + 1e-6)


def test_structural_compliance_must_be_non_negative() -> None:
    with pytest.raises(ValueError, match="structural_compliance_mm_per_n"):
        ContactLaw(load_catalogue()["egg"], structural_compliance_mm_per_n=-0.1)


def _block(modulus_mpa: float, size_mm: float = 16.0) -> ObjectSpec:
    return ObjectSpec(
        name="block",
        width_mm=18.0,
        surface=SurfaceSpec(SurfaceKind.FLAT, size_mm=(size_mm, size_mm), fillet_mm=1.0),
        mass_kg=0.02,
        elastic_modulus_mpa=modulus_mpa,
        mu_gel=0.8,
        mu_dummy=0.6,
    )


@pytest.mark.parametrize("force_n", [0.5, 5.0, 15.0])
def test_rigid_flat_face_on_a_domed_pad_dents_it_as_a_sphere_of_the_domes_radius(force_n: float) -> None:
    """Contact geometry is symmetric in the two surfaces' curvatures: a rigid flat face on a pad
    domed with radius R dents the gel as a rigid sphere of radius R on a flat pad, while the disc
    stays inside the face."""
    dome = GelSpec(dome_radius_mm=25.0)
    on_dome = ContactLaw(_block(1e6, size_mm=40.0), dome).point_at_force(force_n)
    sphere = ContactLaw(_sphere(1e6, radius_mm=25.0), GelSpec()).point_at_force(force_n)
    assert on_dome.gel_depth_mm == pytest.approx(sphere.gel_depth_mm, rel=1e-3)
    assert on_dome.contact_radius_mm == pytest.approx(sphere.contact_radius_mm, rel=1e-3)


def test_a_domed_pad_adds_its_curvature_to_a_spheres() -> None:
    """A sphere of radius R_o on a pad domed with R_d touches as one of 1 / (1/R_o + 1/R_d)."""
    on_dome = ContactLaw(_sphere(1e6, radius_mm=30.0), GelSpec(dome_radius_mm=60.0)).point_at_force(3.0)
    equivalent = ContactLaw(_sphere(1e6, radius_mm=20.0), GelSpec()).point_at_force(3.0)
    assert on_dome.gel_depth_mm == pytest.approx(equivalent.gel_depth_mm, rel=1e-9)


def test_a_flat_faces_disc_on_a_dome_grows_with_load_up_to_the_face() -> None:
    dome = GelSpec(dome_radius_mm=20.0)
    law = ContactLaw(_block(1e6, size_mm=10.0), dome)
    radii = [law.point_at_force(f).contact_radius_mm for f in (0.2, 1.0, 5.0, 50.0, 500.0)]
    assert all(b > a for a, b in itertools.pairwise(radii[:3]))
    face_radius = math.sqrt(10.0 * 10.0 / math.pi)
    assert max(radii) == pytest.approx(face_radius, rel=1e-9)
    # a dome concentrates the load: the gel is dented deeper than under the same face on a flat pad
    flat = ContactLaw(_block(1e6, size_mm=10.0), GelSpec()).point_at_force(5.0)
    assert law.point_at_force(5.0).gel_depth_mm > 2.0 * flat.gel_depth_mm


def test_softer_blocks_flatten_the_dome_less() -> None:
    """On a domed pad the object takes a share of the dome's dent: the softer the block, the
    larger its share (conformity) and the shallower the gel's dent, at equal force."""
    dome = GelSpec(dome_radius_mm=25.0)
    points = [ContactLaw(_block(e), dome).point_at_force(8.0) for e in (2400.0, 6.0, 2.0, 1.0)]
    conformity = [p.conformity for p in points]
    depth = [p.gel_depth_mm for p in points]
    assert all(b > a for a, b in itertools.pairwise(conformity))
    assert all(b < a for a, b in itertools.pairwise(depth))


def test_dome_radius_must_be_a_length() -> None:
    from letac.errors import ConfigError

    with pytest.raises(ConfigError, match="dome_radius_mm"):
        GelSpec(dome_radius_mm=0.0)


def test_the_gels_share_of_the_tangential_displacement_follows_the_compliances() -> None:
    """A rigid object leaves the whole Mindlin displacement to the gel; an object of the gel's
    own material takes half of it (equal tangential compliances (2 - nu) / G)."""
    gel = GelSpec()
    rigid = ContactLaw(_sphere(1e6), gel)
    twin = ContactLaw(replace(_sphere(gel.modulus_mpa), poisson_ratio=gel.poisson_ratio), gel)
    assert rigid.gel_shear_share == pytest.approx(1.0, abs=1e-5)
    assert twin.gel_shear_share == pytest.approx(0.5, rel=1e-12)
    # the displacement the renderer is given is the gel's: its share of 3 mu F / (16 G* a)
    pair = 3.0 * twin.obj.mu_gel * 2.0 / (16.0 * twin.shear_modulus_mpa * 3.0)
    assert twin.shear_compliance_max_mm(2.0, 3.0) == pytest.approx(0.5 * pair, rel=1e-12)


def test_torsion_arm_follows_the_contact_shape() -> None:
    """M_max = mu F rho: rho = 3 pi a / 16 for a Hertzian disc (Johnson 1985, 7.2), L / 4 for a
    line contact of length L, 2 a / 3 for a flat face pressing uniformly."""
    cat = load_catalogue()
    flat_pad = GelSpec()
    tomato = ContactLaw(cat["tomato"], flat_pad)
    a = tomato.point_at_force(5.0).contact_radius_mm
    assert tomato.torsion_arm_mm(5.0) == pytest.approx(3.0 * math.pi * a / 16.0)
    banana = ContactLaw(cat["banana"], flat_pad)
    length = min(cat["banana"].surface.size_mm[0], math.hypot(*flat_pad.pad_size_mm))
    assert banana.torsion_arm_mm(5.0) == pytest.approx(length / 4.0)
    block = ContactLaw(cat["rigid_block"], flat_pad)
    a = block.point_at_force(5.0).contact_radius_mm
    assert block.torsion_arm_mm(5.0) == pytest.approx(2.0 * a / 3.0)
    assert block.torsion_arm_mm(0.0) == 0.0


def _incompressible(**kw: float) -> GelSpec:
    return GelSpec(layer="incompressible", **kw)


@pytest.mark.parametrize("force_n", [2.0, 8.0])
def test_a_rigid_sphere_on_a_thin_incompressible_layer_follows_its_closed_form(force_n: float) -> None:
    """A thin incompressible layer bonded to its backing under a rigid sphere whose contact is
    much wider than the layer: F = 8 pi G R^2 delta^3 / h^3 (lubrication analogy, Johnson 1985
    sec. 5.9), the contact a^2 = 4 R delta twice the geometric overlap's area, and the rim lifted
    by as much as the centre is pressed in; the half-space limit is over ten times deeper here
    (R = 50 mm, h = 0.5 mm: a / h about 4), so it hardly enters the blend."""
    gel = _incompressible(thickness_mm=0.5)
    p = ContactLaw(_sphere(1e6, radius_mm=50.0), gel).point_at_force(force_n)
    closed = (force_n * gel.thickness_mm**3 / (8 * math.pi * gel.shear_modulus_mpa * 50.0**2)) ** (1 / 3)
    assert p.gel_depth_mm == pytest.approx(closed, rel=0.03)
    assert p.sensor_squeeze_mm == pytest.approx(2.0 * p.gel_depth_mm, rel=0.02)  # footprint: 4 R delta
    assert p.gel_relief_mm == pytest.approx(2.0 * p.gel_depth_mm, rel=0.02)


def test_the_incompressible_layer_is_stiffer_and_its_contact_wider_than_the_winkler_bed() -> None:
    dome = 45.0
    block = _block(1e6, size_mm=40.0)
    bed = ContactLaw(block, GelSpec(dome_radius_mm=dome)).point_at_force(5.0)
    layer = ContactLaw(block, _incompressible(dome_radius_mm=dome)).point_at_force(5.0)
    assert layer.gel_depth_mm < 0.8 * bed.gel_depth_mm
    # the footprint the renderer draws, sqrt(2 R_d delta_s), is wider on the bulging layer
    assert layer.sensor_squeeze_mm > 1.1 * bed.sensor_squeeze_mm
    assert bed.gel_relief_mm == pytest.approx(bed.gel_depth_mm)  # no bulge on a bed


def test_a_soft_block_barely_dents_an_incompressible_pad() -> None:
    """Under a block as soft as the gel the layer's relief is a small share of the approach (the
    block takes the dome's dent), where a rigid face is followed by the gel all the way: the
    authors' gel block is 'the most subtle' contact of their four (paper Sec. III-D). The
    softer the block, the smaller the share."""
    pad = _incompressible(dome_radius_mm=45.0)
    points = [ContactLaw(_block(e), pad).point_at_force(4.0) for e in (1e6, 6.0, 2.0, 0.9942)]
    shares = [p.gel_relief_mm / p.sensor_squeeze_mm for p in points]
    assert shares[0] == pytest.approx(1.0, abs=0.02)
    assert all(b < a for a, b in itertools.pairwise(shares))
    assert shares[-1] < 0.4 * shares[0]


def test_the_gel_layer_must_be_a_known_law() -> None:
    from letac.errors import ConfigError

    assert GelSpec().layer == "winkler" and not GelSpec().incompressible
    with pytest.raises(ConfigError, match="incompressible"):
        GelSpec(layer="rubber")
