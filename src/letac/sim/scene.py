"""The MuJoCo scene of one grasp trial: fingers, the object's body, an obstacle, loose contents.

:func:`build_scene` turns an :class:`~letac.physics.objects.ObjectSpec` (and the trial's pose and
the arm trajectory's obstacle) into a compiled ``mujoco.MjModel`` plus
the indices :class:`letac.sim.world.GraspWorld` reads and writes every step (:class:`Scene`).

World frame (the arm trajectories' frame, :mod:`letac.physics.trajectories`): x horizontal in the
finger-pad plane, y the closing axis (from the sensor finger towards the dummy finger), z up.
The sensor pad's image frame has x right (= world x) and y down (= -z). A direction at angle
theta in the pad image (from x towards y) is the world direction (cos theta, 0, -sin theta): a
turn by +theta about world +y.

The simulation runs in the fingers' frame (the arm's end effector, which translates but does not
turn): the arm's acceleration enters as part of the gravity vector, g - a_arm, acting on every
body, and the world (the obstacle) moves by minus the arm's displacement. (MuJoCo's contacts
see a mocap body's motion only as penetration, not as velocity, so a moving obstacle plate in
the fingers' frame is right for its push and approximate only in its contact damping.)

Bodies (MuJoCo units: m, kg, s; our catalogue's mm are converted here, once):

- ``dummy`` and ``sensor``: the two fingers, mocap bodies moved every step to half the fingers'
  opening on either side (the dummy finger at +y, its pad face looking along -y; the gel pad at
  -y). They are drawn, but their geoms collide with nothing: the grasp's forces are the world's
  own (:mod:`letac.sim.world`), applied to the object, not MuJoCo contacts.
- ``object``: a 6-DoF body (joints in the fingers' frame, in this order: slides along x, z, y,
  then hinges about y - its turn in the grasp -, x and z, all through its grasp point), with one
  joint-equality constraint per joint (:data:`OBJECT_JOINTS`): the world switches them on to hold a
  stuck grasp (MuJoCo solves them implicitly, with the obstacle and the beads) and off while the
  object slides. Its geoms come from the catalogue's ``surface`` and
  ``width_mm`` (sphere or ellipsoid with the surface's curvature at the grasp, cylinder, box,
  flat slab), or from the object's own mesh (OBJ/STL) or MJCF file (``ObjectSpec.geometry``).
  Its origin is the grasp point. A box with loose contents (``contents_clearance_mm`` > 0) is a
  hollow shell whose contents are bead bodies inside it.
- ``obstacle`` (collision experiment): a mocap body, a rigid plate above the object's top, placed
  so that the object's highest point touches it when the arm has risen by the trajectory's
  ``obstacle_height_m`` (a plate below, with ``obstacle_above`` false).

Why the fingers are not MuJoCo contacts: MuJoCo's convex soft contact lets friction draw normal
force - a tomato held with 0.25 N, kicked to 0.36 m/s, met 20 N of normal force from the pads
in the next step (measured, with any impratio and noslip setting tried), and a screwdriver
pulled at 1.1 times the law's friction capacity slid 3 mm instead of half a metre. The grasp's
normal force must be the contact law's, so the world applies the law's force and Coulomb friction
itself, and MuJoCo integrates the object, its rotation, the obstacle and the beads.

Symbols (code name -> unit): W0 ``obj.width_mm`` (mm, converted to m here); R ``radius_mm``;
b = W0 / 2 (m) the semi-axis along the grasp; a = sqrt(R b) the in-plane semi-axis of an
ellipsoid whose curvature radius at the grasp point is R (the curvature of an ellipsoid at the
end of its b axis, in the plane of its a axis, is b / a^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from letac.errors import ConfigError

if TYPE_CHECKING:
    import mujoco

    from letac.physics.objects import ObjectSpec
    from letac.physics.trajectories import ArmTrajectory

__all__ = [
    "BEAD_RADIUS_MM",
    "FINGER_PAD_HALF_MM",
    "OBJECT_JOINTS",
    "OBSTACLE_FRICTION",
    "Scene",
    "build_scene",
    "object_extent_z_m",
    "object_geometry_xml",
    "rotation_about_y",
]

#: Half extents of each finger's pad block (x, thickness y, z), mm. Estimate: a WSG 50 finger
#: carrying a GelSight Mini, about 30 mm square at the contact, the gel window inside it.
FINGER_PAD_HALF_MM = (15.0, 3.0, 15.0)
#: Bead radius of loose contents, mm (estimate: the box's beads as eight lumps, few enough to keep
#: the shaking trials fast; their mass and free travel are the catalogue's).
BEAD_RADIUS_MM = 7.0
#: Wall thickness of a hollow shell holding contents, mm (estimate: paperboard).
SHELL_WALL_MM = 1.5
#: Obstacle plate: half extents (x, y, thickness z), mm, and friction (estimate: a rigid shelf).
OBSTACLE_HALF_MM = (150.0, 150.0, 5.0)
OBSTACLE_FRICTION = 0.3
#: The object's joints, in order (each with a joint-equality "lock" of the same name + "_lock").
OBJECT_JOINTS = ("obj_x", "obj_z", "obj_y", "obj_ty", "obj_tx", "obj_tz")
#: Stiffness of a lock (MuJoCo solref: time constant two physics steps, critically damped;
#: solimp: impedance 0.99-0.999, so a lock gives way by less than 1 % of a sudden load's
#: one-step motion - its force is then the holding force, not a soft spring's transient).
LOCK_SOLREF = (0.002, 1.0)
LOCK_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
#: Contact bits: the obstacle touches the object only, beads the shell and each other; the
#: fingers nothing.
_OBJ, _OBSTACLE, _BEAD = 1, 4, 8


def rotation_about_y(theta_deg: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a turn by ``theta_deg`` about world +y (a turn by theta
    in the pad image, see the module docstring)."""
    h = math.radians(theta_deg) / 2.0
    return (math.cos(h), 0.0, math.sin(h), 0.0)


def _quat_str(q: tuple[float, float, float, float]) -> str:
    return " ".join(f"{v:.12g}" for v in q)


def _vec(v: tuple[float, ...] | list[float] | np.ndarray) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


@dataclass(frozen=True)
class Scene:
    """A compiled trial scene and the indices the world uses.

    ``object_qpos``/``object_qvel``: first index of the object's six joints in ``qpos``/``qvel``
    (:data:`OBJECT_JOINTS`: m, m, m, rad, rad, rad from the start pose); ``object_locks``: the
    ids of their joint-equality locks;
    ``sensor_mocap``/``dummy_mocap``: the fingers' mocap indices;
    ``object_geoms`` the object's (shell) geoms; ``bead_bodies`` the loose contents' bodies
    (each ``bead_mass_kg``); ``object_mass_kg`` the shell's mass as MuJoCo compiled it;
    ``obstacle_mocap`` the obstacle's mocap index (-1: none) and ``obstacle_pos_m`` its start.
    """

    model: mujoco.MjModel
    object_body: int
    object_qpos: int
    object_qvel: int
    object_locks: tuple[int, ...]
    sensor_mocap: int
    dummy_mocap: int
    object_geoms: tuple[int, ...]
    bead_bodies: tuple[int, ...]
    bead_mass_kg: float
    object_mass_kg: float
    obstacle_mocap: int = -1
    obstacle_pos_m: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _ellipsoid_axes_m(r1_mm: float, r2_mm: float, b_m: float) -> tuple[float, float]:
    """In-plane semi-axes (m) of an ellipsoid of grasp semi-axis b whose curvature radii at the
    grasp point are r1, r2 (mm): a = sqrt(R b)."""
    return math.sqrt(r1_mm * 1e-3 * b_m), math.sqrt(r2_mm * 1e-3 * b_m)


def object_geometry_xml(obj: ObjectSpec, contact_bits: str) -> str:
    """MJCF geoms of the object built from its surface and width (object frame: centre at the
    origin, world axes at no rotation). The shell's ``mass_kg`` goes on its single geom, or is
    shared by a hollow shell's walls by area."""
    s = obj.surface
    b = obj.width_mm * 0.5e-3
    q_axis = _quat_str(rotation_about_y(s.axis_deg))
    # contents without clearance move with the shell
    mass = obj.mass_kg + (obj.contents_mass_kg if obj.contents_clearance_mm <= 0.0 else 0.0)
    kind = s.kind
    if kind == "sphere":
        a, _ = _ellipsoid_axes_m(s.radius_mm, s.radius_mm, b)
        if abs(a - b) < 1e-9:
            return f'<geom name="obj0" type="sphere" size="{b:.9g}" mass="{mass:.9g}" {contact_bits}/>'
        return (
            f'<geom name="obj0" type="ellipsoid" size="{a:.9g} {b:.9g} {a:.9g}" mass="{mass:.9g}" '
            f"{contact_bits}/>"
        )
    if kind == "ellipsoid":
        a1, a2 = _ellipsoid_axes_m(s.radius_mm, s.radius2_mm, b)
        return (
            f'<geom name="obj0" type="ellipsoid" size="{a1:.9g} {b:.9g} {a2:.9g}" quat="{q_axis}" '
            f'mass="{mass:.9g}" {contact_bits}/>'
        )
    if kind == "cylinder":
        # the cylinder's axis lies in the pad plane at axis_deg; its radius is the grasp's
        # half-width (the curvature the renderer uses is the surface's own radius)
        half_len = s.size_mm[0] * 0.5e-3
        q = _quat_str(rotation_about_y(s.axis_deg + 90.0))  # local z (MuJoCo's axis) -> pad axis
        return (
            f'<geom name="obj0" type="cylinder" size="{b:.9g} {half_len:.9g}" quat="{q}" '
            f'mass="{mass:.9g}" {contact_bits}/>'
        )
    # box and flat: a block of the surface's footprint across the grasp width
    hx, hz = s.size_mm[0] * 0.5e-3, s.size_mm[1] * 0.5e-3
    if obj.contents_clearance_mm > 0.0:
        return _hollow_shell_xml(hx, b, hz, q_axis, mass, contact_bits)
    return (
        f'<geom name="obj0" type="box" size="{hx:.9g} {b:.9g} {hz:.9g}" quat="{q_axis}" '
        f'mass="{mass:.9g}" {contact_bits}/>'
    )


def _hollow_shell_xml(hx: float, hy: float, hz: float, quat: str, mass: float, bits: str) -> str:
    """Six walls of a closed box of outer half extents (hx, hy, hz) m, the mass split by area."""
    t = SHELL_WALL_MM * 0.5e-3  # half thickness
    walls = [
        ((hx - t, 0.0, 0.0), (t, hy, hz)),
        ((-(hx - t), 0.0, 0.0), (t, hy, hz)),
        ((0.0, hy - t, 0.0), (hx, t, hz)),
        ((0.0, -(hy - t), 0.0), (hx, t, hz)),
        ((0.0, 0.0, hz - t), (hx, hy, t)),
        ((0.0, 0.0, -(hz - t)), (hx, hy, t)),
    ]
    areas = [4.0 * (h[0] * h[1] + h[1] * h[2] + h[0] * h[2]) / 3.0 for _, h in walls]
    total = sum(areas)
    parts = [f'<body name="shell" quat="{quat}">']
    for i, ((px, py, pz), (sx, sy, sz)) in enumerate(walls):
        parts.append(
            f'<geom name="obj{i}" type="box" pos="{px:.9g} {py:.9g} {pz:.9g}" '
            f'size="{sx:.9g} {sy:.9g} {sz:.9g}" mass="{mass * areas[i] / total:.9g}" {bits}/>'
        )
    parts.append("</body>")
    return "".join(parts)


def _bead_positions_m(obj: ObjectSpec, n_max: int = 27) -> list[tuple[float, float, float]]:
    """Bead centres inside the shell (object frame, m): a grid filling the interior from the
    bottom, leaving ``contents_clearance_mm`` of free travel above and beside the pile."""
    s = obj.surface
    r = BEAD_RADIUS_MM * 1e-3
    wall = SHELL_WALL_MM * 1e-3
    inner = (s.size_mm[0] * 1e-3 - 2 * wall, obj.width_mm * 1e-3 - 2 * wall, s.size_mm[1] * 1e-3 - 2 * wall)
    free = obj.contents_clearance_mm * 1e-3
    counts = [max(1, int((inner[0] - free) // (2 * r))), max(1, int(inner[1] // (2 * r)))]
    counts.append(max(1, int((inner[2] - free) // (2 * r))))
    out: list[tuple[float, float, float]] = []
    for k in range(counts[2]):
        for j in range(counts[1]):
            for i in range(counts[0]):
                x = -0.5 * inner[0] + r + 2 * r * i + 0.5 * (inner[0] - free - 2 * r * counts[0])
                y = -0.5 * inner[1] + r + 2 * r * j + 0.5 * (inner[1] - 2 * r * counts[1])
                z = -0.5 * inner[2] + r + 2 * r * k + 1e-5
                out.append((x, y, z))
                if len(out) >= n_max:
                    return out
    return out


def _user_geometry(obj: ObjectSpec) -> tuple[str, str]:
    """(asset XML, mesh name) for an object with its own mesh file; ("", "") when it has none or
    an MJCF file instead. The path is the one ``GeometrySpec.resolved`` checked when the objects
    file was read (a missing file is MuJoCo's compile error, turned into a ConfigError below)."""
    geo = obj.geometry
    if geo is None or not geo.mesh:
        return "", ""
    asset = f'<mesh name="objmesh" file="{geo.mesh}" scale="{_vec([geo.mesh_scale] * 3)}"/>'
    return asset, "objmesh"


def build_scene(
    obj: ObjectSpec,
    *,
    contact_center_mm: tuple[float, float],
    axis_deg: float,
    opening_mm: float,
    grasp_offset_mm: tuple[float, float] = (0.0, 0.0),
    trajectory: ArmTrajectory | None,
    gravity_m_s2: float,
    timestep_s: float,
) -> Scene:
    """Compile the MuJoCo model of one trial (see the module docstring).

    ``contact_center_mm`` is where on the pad (image frame, mm, y down) the object's grasp point
    lies, ``axis_deg`` the trial's extra in-plane turn of the object, ``opening_mm`` the fingers'
    initial opening (their faces' distance, mm), ``grasp_offset_mm`` where on the object (x, z mm
    from its centre, before the turn) the grasp point is: the shape is shifted by minus it.
    """
    import mujoco

    bits = f'contype="{_OBJ}" conaffinity="{_OBSTACLE | _BEAD}"'
    geo = obj.geometry
    mesh_asset, mesh_name = _user_geometry(obj)
    if mesh_name:
        geoms = f'<geom name="obj0" type="mesh" mesh="{mesh_name}" mass="{obj.mass_kg:.9g}" {bits}/>'
    elif geo is not None and geo.mjcf:
        geoms = ""
    else:
        geoms = object_geometry_xml(obj, bits)
    beads = _bead_positions_m(obj) if obj.contents_clearance_mm > 0.0 and obj.contents_mass_kg > 0.0 else []
    bead_mass = obj.contents_mass_kg / len(beads) if beads else 0.0
    e = obj.contents_restitution
    zeta = -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2) if e > 0.0 else 1.0
    cx, cy = contact_center_mm
    gx, gz = grasp_offset_mm[0] * 1e-3, grasp_offset_mm[1] * 1e-3
    q_obj = rotation_about_y(axis_deg)
    # the object's grasp point sits at the pad point (cx, cy): world x = cx, z = -cy
    obj_pos = (cx * 1e-3, 0.0, -cy * 1e-3)
    c_t, s_t = math.cos(math.radians(axis_deg)), math.sin(math.radians(axis_deg))
    # beads are top-level bodies (MuJoCo's free joints), placed inside the turned shell
    bead_xml = "".join(
        f'<body name="bead{i}" pos="{obj_pos[0] + c_t * (p[0] - gx) + s_t * (p[2] - gz):.9g} {p[1]:.9g} '
        f'{obj_pos[2] - s_t * (p[0] - gx) + c_t * (p[2] - gz):.9g}"><freejoint/>'
        f'<geom type="sphere" size="{BEAD_RADIUS_MM * 1e-3:.9g}" mass="{bead_mass:.9g}" '
        f'priority="1" contype="{_BEAD}" conaffinity="{_BEAD | _OBJ}" condim="3" friction="0.4 0 0" '
        f'solref="0.004 {zeta:.6g}"/></body>'
        for i, p in enumerate(beads)
    )
    px, py, pz = (v * 1e-3 for v in FINGER_PAD_HALF_MM)
    half_open = 0.5 * opening_mm * 1e-3
    pad = f'type="box" size="{px:.9g} {py:.9g} {pz:.9g}" contype="0" conaffinity="0"'
    obstacle_xml = ""
    has_obstacle = trajectory is not None and trajectory.obstacle_height_m is not None
    if has_obstacle:
        # placed once the object's extent is known (after compiling), see _place_obstacle
        hx, hy, hz = (v * 1e-3 for v in OBSTACLE_HALF_MM)
        obstacle_xml = (
            f'<body name="obstacle" mocap="true" pos="0 0 10"><geom name="obstacle" type="box" '
            f'size="{hx:.9g} {hy:.9g} {hz:.9g}" priority="1" contype="{_OBSTACLE}" conaffinity="0" '
            f'condim="3" friction="{OBSTACLE_FRICTION} 0 0" solref="0.002 1"/></body>'
        )
    axes = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}
    joints = "".join(
        f'<joint name="{n}" type="{"slide" if n[4] != "t" else "hinge"}" axis="{axes[n[-1]]}"/>'
        for n in OBJECT_JOINTS
    )
    locks = "".join(
        f'<joint name="{n}_lock" joint1="{n}" polycoef="0 0 0 0 0" active="false" '
        f'solref="{_vec(LOCK_SOLREF)}" solimp="{_vec(LOCK_SOLIMP)}"/>'
        for n in OBJECT_JOINTS
    )
    xml = f"""<mujoco model="letac-grasp">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep_s:.9g}" gravity="0 0 {-gravity_m_s2:.9g}" integrator="Euler"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <default><geom rgba="0.85 0.6 0.35 1"/></default>
  <asset>{mesh_asset}<texture name="sky" type="skybox" builtin="gradient" rgb1="0.75 0.8 0.88"
    rgb2="0.25 0.27 0.32" width="64" height="64"/></asset>
  <worldbody>
    <light name="key" pos="0.3 -0.4 0.6" dir="-0.3 0.4 -0.6" diffuse="0.8 0.8 0.8"/>
    <light name="fill" pos="-0.4 0.3 0.3" dir="0.4 -0.3 -0.3" diffuse="0.3 0.3 0.3"/>
    <camera name="side" pos="0.22 -0.16 0.1" xyaxes="0.59 0.81 0 -0.27 0.2 0.94" fovy="45"/>
    {obstacle_xml}
    <body name="dummy" mocap="true" pos="0 {half_open + py:.9g} 0">
      <geom name="dummy_pad" {pad} rgba="0.3 0.3 0.35 1"/>
    </body>
    <body name="sensor" mocap="true" pos="0 {-(half_open + py):.9g} 0">
      <geom name="gel_pad" {pad} rgba="0.75 0.75 0.8 1"/>
    </body>
    <body name="object" pos="{_vec(obj_pos)}" quat="{_quat_str(q_obj)}">
      {joints}
      <body name="shape" pos="{-gx:.9g} 0 {-gz:.9g}">{geoms}</body>
    </body>
    {bead_xml}
  </worldbody>
  <equality>{locks}</equality>
</mujoco>"""
    if geo is not None and geo.mjcf:
        spec = mujoco.MjSpec.from_string(xml)
        _attach_user_mjcf(spec, obj)
        model = spec.compile()
    else:
        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as exc:  # a user's mesh MuJoCo cannot read
            raise ConfigError(f"objects.{obj.name}.geometry: MuJoCo refused the geometry ({exc})") from exc
    scene = _index(model, obj, bead_mass)
    if has_obstacle:
        assert trajectory is not None and trajectory.obstacle_height_m is not None
        scene = _place_obstacle(scene, trajectory.obstacle_height_m, above=trajectory.obstacle_above)
    return scene


def _attach_user_mjcf(spec: mujoco.MjSpec, obj: ObjectSpec) -> None:
    """Attach the ``<body name="object">`` of a user's MJCF file rigidly to the object body."""
    import mujoco

    assert obj.geometry is not None
    path = Path(obj.geometry.mjcf)  # checked by GeometrySpec.resolved when the file was read
    try:
        child = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise ConfigError(f"objects.{obj.name}.geometry.mjcf: MuJoCo could not read {path} ({exc})") from exc
    src = child.body("object")
    if src is None:
        raise ConfigError(
            f'objects.{obj.name}.geometry.mjcf: {path} has no <body name="object">; put the geoms in one'
        )
    frame = spec.body("shape").add_frame()
    frame.attach_body(src, "user_", "")
    for body in spec.bodies:
        if body.name.startswith("user_"):
            for i, g in enumerate(body.geoms):
                g.contype, g.conaffinity = _OBJ, _OBSTACLE | _BEAD
                if not g.name:
                    g.name = f"{body.name}_geom{i}"


def object_extent_z_m(scene: Scene) -> tuple[float, float]:
    """(lowest, highest) world z of the object's geoms at the compiled pose, m: each geom's
    exact support along z (sphere, capsule, cylinder, box, ellipsoid; a mesh's vertices)."""
    import mujoco

    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lo, hi = math.inf, -math.inf
    for g in scene.object_geoms:
        rz = data.geom_xmat[g].reshape(3, 3)[2]  # world z of the geom's local axes
        size = model.geom_size[g]
        kind = int(model.geom_type[g])
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            reach = float(size[0])
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            reach = float(size[0] + abs(rz[2]) * size[1])
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            reach = float(abs(rz[2]) * size[1] + size[0] * math.sqrt(max(0.0, 1.0 - rz[2] ** 2)))
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            reach = float(np.abs(rz) @ size)
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            reach = float(np.linalg.norm(rz * size))
        elif kind == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = int(model.geom_dataid[g])
            start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
            z = model.mesh_vert[start : start + count] @ rz
            lo = min(lo, float(data.geom_xpos[g][2] + z.min()))
            hi = max(hi, float(data.geom_xpos[g][2] + z.max()))
            continue
        else:
            reach = float(model.geom_rbound[g])
        lo = min(lo, float(data.geom_xpos[g][2] - reach))
        hi = max(hi, float(data.geom_xpos[g][2] + reach))
    return lo, hi


def _place_obstacle(scene: Scene, height_m: float, *, above: bool) -> Scene:
    """Put the obstacle plate so that the object's top (bottom) touches it after the arm has
    risen (sunk) by ``height_m`` from the start; returns the scene with its start position."""
    import dataclasses

    import mujoco

    model = scene.model
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle")
    body = int(model.geom_bodyid[g])
    lo, hi = object_extent_z_m(scene)
    hz = float(model.geom_size[g][2])
    x = float(scene.model.body_pos[scene.object_body][0])
    pos = (x, 0.0, hi + height_m + hz) if above else (x, 0.0, lo - height_m - hz)
    model.body_pos[body] = pos
    return dataclasses.replace(scene, obstacle_mocap=int(model.body_mocapid[body]), obstacle_pos_m=pos)


def _index(model: mujoco.MjModel, obj: ObjectSpec, bead_mass: float) -> Scene:
    import mujoco

    obj_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    first = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, OBJECT_JOINTS[0])
    locks = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"{n}_lock") for n in OBJECT_JOINTS)
    dummy_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "dummy")
    sensor_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "sensor")
    beads = tuple(i for i in range(model.nbody) if model.body(i).name.startswith("bead"))
    shell_bodies = {
        i
        for i in range(model.nbody)
        if i == obj_body or (model.body_rootid[i] == obj_body and i not in beads)
    }
    geoms = tuple(
        int(g)
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in shell_bodies and model.geom_contype[g] == _OBJ
    )
    if not geoms:
        raise ConfigError(f"objects.{obj.name}.geometry: the object has no geometry to grasp")
    mass = float(sum(model.body_mass[i] for i in shell_bodies))
    return Scene(
        model=model,
        object_body=obj_body,
        object_qpos=int(model.jnt_qposadr[first]),
        object_qvel=int(model.jnt_dofadr[first]),
        object_locks=locks,
        sensor_mocap=int(model.body_mocapid[sensor_body]),
        dummy_mocap=int(model.body_mocapid[dummy_body]),
        object_geoms=geoms,
        bead_bodies=beads,
        bead_mass_kg=bead_mass,
        object_mass_kg=mass,
    )
