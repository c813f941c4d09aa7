"""The MuJoCo scene of a trial: the object's geometry from its surface (curvature and width as the
catalogue says), users' meshes and MJCF files (mass rescaled, clear errors), the obstacle where
the trajectory says the tip meets it, and the pose the sensor is shown."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from letac.errors import ConfigError
from letac.physics import trajectories
from letac.physics.gripper import GripperLimits
from letac.physics.objects import load_catalogue, load_objects_toml
from letac.sim.scene import build_scene, object_extent_z_m
from letac.sim.world import GraspWorld, TrialSetup

CAT = load_catalogue()
EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"


def _scene(name: str, **kw: object):  # type: ignore[no-untyped-def]
    args: dict[str, object] = {
        "contact_center_mm": (0.0, 0.0),
        "axis_deg": 0.0,
        "opening_mm": CAT[name].width_mm + 4.0,
        "trajectory": None,
        "gravity_m_s2": 9.81,
        "timestep_s": 1e-3,
    }
    args.update(kw)
    return build_scene(CAT[name], **args)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["tomato", "egg", "avocado", "bagel"])
def test_round_geometry_has_the_catalogue_width_and_curvature(name: str) -> None:
    """An ellipsoid of grasp semi-axis b = W0 / 2 and in-plane semi-axes a = sqrt(R b) has, at the
    end of its b axis, curvature radius a^2 / b = R: checked on the compiled geom."""
    obj = CAT[name]
    sc = _scene(name)
    g = sc.object_geoms[0]
    size = sc.model.geom_size[g]
    b = size[1] if sc.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_ELLIPSOID else size[0]
    assert 2e3 * b == pytest.approx(obj.width_mm)
    if sc.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        r1 = obj.surface.radius_mm
        r2 = obj.surface.radius2_mm if obj.surface.kind == "ellipsoid" else r1
        assert 1e3 * size[0] ** 2 / size[1] == pytest.approx(r1)
        assert 1e3 * size[2] ** 2 / size[1] == pytest.approx(r2)
    assert sc.object_mass_kg == pytest.approx(obj.mass_kg)


def test_box_of_beads_is_a_hollow_shell_with_its_contents_inside() -> None:
    obj = CAT["box_of_beads"]
    sc = _scene("box_of_beads")
    assert len(sc.object_geoms) == 6 and len(sc.bead_bodies) > 0
    assert sc.bead_mass_kg * len(sc.bead_bodies) == pytest.approx(obj.contents_mass_kg)
    assert sc.object_mass_kg == pytest.approx(obj.mass_kg)
    data = mujoco.MjData(sc.model)
    mujoco.mj_forward(sc.model, data)
    half = np.array([obj.surface.size_mm[0], obj.width_mm, obj.surface.size_mm[1]]) * 0.5e-3
    for b in sc.bead_bodies:
        assert np.all(np.abs(data.xpos[b]) < half)  # every bead starts inside the box


def test_obstacle_sits_where_the_tip_meets_it_after_the_trajectorys_rise() -> None:
    tr = trajectories.collision(overtravel_mm=10.0)
    sc = _scene("screwdriver", trajectory=tr, axis_deg=7.0)
    assert tr.obstacle_height_m is not None
    _, top = object_extent_z_m(sc)
    g = mujoco.mj_name2id(sc.model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle")
    bottom = sc.obstacle_pos_m[2] - sc.model.geom_size[g][2]
    assert bottom - top == pytest.approx(tr.obstacle_height_m)
    # the tip is the shaft's end (screwdriver.xml): 145 mm above the grasp, turned by 7 degrees
    assert top == pytest.approx(
        0.145 * math.cos(math.radians(7.0)) + 0.003 * math.sin(math.radians(7.0)), abs=1e-6
    )


def _bottle_mesh(path: Path, radius_mm: float = 30.0, height_mm: float = 100.0, n: int = 24) -> None:
    """An OBJ prism (closed cylinder) around z, in mm, centred on the origin."""
    lines = []
    for z in (-height_mm / 2, height_mm / 2):
        for i in range(n):
            t = 2 * math.pi * i / n
            lines.append(f"v {radius_mm * math.cos(t):.4f} {radius_mm * math.sin(t):.4f} {z:.4f}")
    for i in range(n):
        j = (i + 1) % n
        lines.append(f"f {i + 1} {j + 1} {n + j + 1}")
        lines.append(f"f {i + 1} {n + j + 1} {n + i + 1}")
    for i in range(1, n - 1):
        lines.append(f"f 1 {i + 2} {i + 1}")
        lines.append(f"f {n + 1} {n + i + 1} {n + i + 2}")
    path.write_text("\n".join(lines) + "\n")


def _objects_file(tmp_path: Path, geometry: str) -> Path:
    f = tmp_path / "objects.toml"
    f.write_text(
        "[objects.bottle]\nwidth_mm = 60.0\nmass_kg = 0.35\nelastic_modulus_mpa = 70000.0\n"
        'mu_gel = 0.3\nmu_dummy = 0.21\nsurface = { kind = "cylinder", radius_mm = 30.0, '
        f"size_mm = [100.0, 60.0], axis_deg = 90.0 }}\ngeometry = {geometry}\n"
    )
    return f


def test_a_users_mesh_becomes_the_object_with_the_files_mass(tmp_path: Path) -> None:
    _bottle_mesh(tmp_path / "bottle.obj")
    obj = load_objects_toml(_objects_file(tmp_path, '{ mesh = "bottle.obj" }'))["bottle"]
    assert obj.geometry is not None and Path(obj.geometry.mesh).is_absolute()
    w = GraspWorld(
        obj, None, setup=TrialSetup(), hand_over=False, gripper_limits=GripperLimits(force_noise_n=0.0)
    )
    assert w._m_kg == pytest.approx(0.35)
    lo, hi = object_extent_z_m(w.scene)
    assert hi - lo == pytest.approx(0.1, abs=1e-6)  # the mesh's 100 mm, scaled from mm


def test_the_shipped_bottle_mjcf_is_held_and_rescaled() -> None:
    obj = load_objects_toml(EXAMPLES / "glass-bottle.toml")["glass_bottle"]
    probe = GraspWorld(obj, None, setup=TrialSetup(), hand_over=False)
    squeeze = probe.law.squeeze_at(1.5 * 0.35 * 9.81 / (obj.mu_gel + obj.mu_dummy))
    w = GraspWorld(
        obj,
        None,
        setup=TrialSetup(),
        hand_over=False,
        initial_width_mm=obj.width_mm - squeeze,
        gripper_limits=GripperLimits(force_noise_n=0.0),
    )
    w.advance(0.5)
    assert w._m_kg == pytest.approx(0.35) and not w.dropped and abs(w.status.slip_z_mm) < 0.05


@pytest.mark.parametrize(
    ("geometry", "message"),
    [
        ('{ mesh = "missing.stl" }', "geometry.mesh: file"),
        ('{ mesh = "bottle.ply" }', "geometry.mesh must be an .obj or .stl file"),
        ('{ mjcf = "a.xml", mesh = "b.obj" }', "exactly one of mesh"),
        ("{ scale = 2.0 }", "geometry"),
    ],
)
def test_bad_geometry_is_refused_naming_the_field(tmp_path: Path, geometry: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_objects_toml(_objects_file(tmp_path, geometry))


def test_an_mjcf_without_an_object_body_is_refused(tmp_path: Path) -> None:
    (tmp_path / "shape.xml").write_text('<mujoco><worldbody><body name="bottle"/></worldbody></mujoco>')
    obj = load_objects_toml(_objects_file(tmp_path, '{ mjcf = "shape.xml" }'))["bottle"]
    with pytest.raises(ConfigError, match='no <body name="object">'):
        GraspWorld(obj, None, setup=TrialSetup())


def test_the_sensor_sees_the_objects_pose() -> None:
    """A block turned in the grasp shows a turned imprint; the torque on the gel twists its markers
    the other way round from the load; and a grasp near the edge puts the contact there."""
    from letac.tactile.render import GelSightRenderer

    obj = replace(CAT["rigid_block"], relaxation_fraction=0.0)
    w = GraspWorld(
        obj,
        None,
        setup=TrialSetup(contact_center_mm=(4.0, -2.0)),
        hand_over=False,
        initial_width_mm=obj.width_mm - 0.3,
    )
    w.advance(0.01)
    w.data.qpos[w._oq + 3] = math.radians(12.0)  # turn the object in the grasp
    patch = w.contact_patch()
    assert patch is not None
    assert patch.surface.axis_deg == pytest.approx(obj.surface.axis_deg + 12.0, abs=1e-6)
    assert patch.center_mm == pytest.approx((4.0, -2.0), abs=0.05)
    twisted = replace(patch, twist_rad=0.02, shear_mm=(0.0, 0.0))
    renderer = GelSightRenderer()
    frame = renderer.render(twisted, seq=0, with_truth=True)
    assert frame.truth is not None
    disp = frame.truth.marker_disp_px
    ref = frame.truth.marker_ref_px
    cfg = renderer.config
    centre = np.array(
        [
            (cfg.width_px - 1) / 2 + patch.center_mm[0] / cfg.mm_per_px,
            (cfg.height_px - 1) / 2 + patch.center_mm[1] / cfg.pitch_y_mm,
        ]
    )
    r = ref - centre
    # a positive twist moves markers along (-r_y, r_x): their cross product with r is positive
    cross = r[:, 0] * disp[:, 1] - r[:, 1] * disp[:, 0]
    moved = np.linalg.norm(disp, axis=1) > 0.05
    assert moved.sum() > 5 and np.mean(cross[moved] > 0) > 0.9
