"""Generate ``urdf/nao.urdf`` and ``urdf/nao.xml``: the RoboCup 3D (SimSpark) Nao, "type 0".

``nao.urdf`` is the PyBullet model, ``nao.xml`` the same robot in MuJoCo's MJCF:
both are written from the same tables by the same conversion (:func:`layout`,
:func:`to_urdf`, :func:`inertia_diag`), so the two engines get one model.

The tables below are copied from ``docs/reference/simspark_nao.md``,
which reads them from the SimSpark server's Nao description files
(``rcssserver3d/data/rsg/agent/nao/nao.rsg``, ``naoneckhead.rsg``,
``naoarm.rsg``, ``naoleg.rsg`` and ``hingejoint.rsg``). They are kept in the
server's frame and units (x right, y forward, z up; metres, kilograms,
degrees) so they can be checked line by line against the rsg files; the
conversion to the URDF frame (x forward, y left, z up) happens in one place,
:func:`to_urdf`.

Layout rules (shared with the rest of nao-walk, which relies on the names):

* ``LR = +1`` for the right side and ``-1`` for the left, as in the server,
  so left bodies end up at +y in the URDF.
* Every child link's frame sits at its joint's anchor; the body's centre
  (inertial, visual and collision origin) is then at ``-anchor`` in the link
  frame. The base link ``torso`` has its frame at the torso box centre.
* Joint axes are the server axes converted to the URDF frame, so every joint
  keeps the server's positive direction (right-hand rule about the axis).
* The neck "capsule" follows ODE's convention (``dMassSetCapsuleTotal``):
  ``length`` is the cylindrical section, without the two hemispherical caps.

Run ``python urdf/generate_nao_urdf.py [OUT_DIR]``: it rewrites ``nao.urdf`` and
``nao.xml`` (in ``urdf/`` by default) with deterministic formatting, so the
committed files are reproduced byte for byte. Only numpy and the standard
library are used.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

URDF_PATH = Path(__file__).with_name("nao.urdf")
MJCF_PATH = Path(__file__).with_name("nao.xml")
#: The foot box (size, centre from the ankle; server frame, m) by era: rcssserver3d
#: 0.6.6 (May 2012, commit f3e8d289 of naoleg.rsg) made it 2 cm high at -0.04; before,
#: the paper's era, 3 cm at -0.035. The sole is 0.05 m below the ankle in both; the
#: ankle-roll anchor (0, -0.03, 0.035 from the foot centre) was not changed, so today
#: the roll axis sits 5 mm below the pitch axis and in 2008 on it.
FEET_BY_ERA = {
    "2012": ((0.08, 0.16, 0.02), (0, 0.03, -0.04)),
    "2008": ((0.08, 0.16, 0.03), (0, 0.03, -0.035)),
}
#: The model files of each era: stem of the .urdf and .xml.
MODEL_STEMS = {"2012": "nao", "2008": "nao_2008"}

# The server's effector speed limit, 351.77 deg/s, for every joint.
VELOCITY_LIMIT = 6.1395
# Placeholder: the rsg files read give no motor torque; the env passes its own.
EFFORT_LIMIT = 10.0

#: Velocity actuator gain kv (N m s/rad): MuJoCo's velocity actuator is a damper
#: kv (u - qd), clipped to forcerange; PyBullet's velocity motor is a constraint.
MOTOR_KV = 10.0
#: Reflected rotor inertia (kg m^2) MuJoCo needs for a stable 5 ms step with that damper.
JOINT_ARMATURE = 0.03
#: How far (m) each foot's touch site reaches past the foot box on every side.
SOLE_MARGIN = 0.005


class Body(NamedTuple):
    """A rigid body: its shape, mass and centre offset from its parent's centre."""

    name: str
    parent: str | None
    shape: str  # "box" (sx, sy, sz), "sphere" (r,), "capsule" (r, length)
    size: tuple[float, ...]  # server frame
    mass: float
    offset: tuple[float, float, float]  # server frame, from the parent's centre
    collides: bool  # only the bodies that collide in the server get a collision


class Joint(NamedTuple):
    """A hinge: parent and child bodies, server axis, anchor in the child frame."""

    name: str
    parent: str
    child: str
    axis: tuple[float, float, float]  # server frame
    anchor: tuple[float, float, float]  # server frame, from the child's centre
    limits_deg: tuple[float, float]


def head_tables() -> tuple[list[Body], list[Joint]]:
    """Torso, neck and head (nao.rsg, naoneckhead.rsg)."""
    bodies = [
        Body("torso", None, "box", (0.10, 0.10, 0.18), 1.2171, (0, 0, 0), True),
        Body("neck", "torso", "capsule", (0.015, 0.08), 0.050, (0, 0, 0.09), False),
        Body("head", "neck", "sphere", (0.065,), 0.350, (0, 0, 0.065), True),
    ]
    joints = [
        Joint("hj1", "torso", "neck", (0, 0, 1), (0, 0, 0), (-120, 120)),
        Joint("hj2", "neck", "head", (1, 0, 0), (0, 0, -0.005), (-45, 45)),
    ]
    return bodies, joints


def arm_tables(side: str) -> tuple[list[Body], list[Joint]]:
    """One arm (naoarm.rsg); ``side`` is "l" or "r"."""
    lr = 1 if side == "r" else -1
    right = side == "r"
    s = side
    bodies = [
        Body(f"{s}_shoulder", "torso", "sphere", (0.01,), 0.070, (lr * 0.098, 0, 0.075), False),
        Body(
            f"{s}_upperarm",
            f"{s}_shoulder",
            "box",
            (0.07, 0.08, 0.06),
            0.150,
            (lr * 0.01, 0.02, 0),
            True,
        ),
        Body(
            f"{s}_elbow",
            f"{s}_upperarm",
            "sphere",
            (0.01,),
            0.035,
            (lr * -0.01, 0.07, 0.009),
            False,
        ),
        Body(f"{s}_lowerarm", f"{s}_elbow", "box", (0.05, 0.11, 0.05), 0.200, (0, 0.05, 0), True),
    ]
    joints = [
        Joint(f"{s}aj1", "torso", f"{s}_shoulder", (1, 0, 0), (0, 0, 0), (-120, 120)),
        Joint(
            f"{s}aj2",
            f"{s}_shoulder",
            f"{s}_upperarm",
            (0, 0, 1),
            (-lr * 0.01, -0.02, 0),
            (-95, 1) if right else (-1, 95),
        ),
        Joint(f"{s}aj3", f"{s}_upperarm", f"{s}_elbow", (0, 1, 0), (0, 0, 0), (-120, 120)),
        Joint(
            f"{s}aj4",
            f"{s}_elbow",
            f"{s}_lowerarm",
            (0, 0, 1),
            (0, -0.05, 0),
            (-1, 90) if right else (-90, 1),
        ),
    ]
    return bodies, joints


def leg_tables(side: str, foot: str = "2012") -> tuple[list[Body], list[Joint]]:
    """One leg (naoleg.rsg); ``side`` is "l" or "r", ``foot`` a key of :data:`FEET_BY_ERA`."""
    foot_size, foot_at = FEET_BY_ERA[foot]
    lr = 1 if side == "r" else -1
    right = side == "r"
    s = side
    bodies = [
        Body(f"{s}_hip1", "torso", "sphere", (0.01,), 0.090, (lr * 0.055, -0.01, -0.115), False),
        Body(f"{s}_hip2", f"{s}_hip1", "sphere", (0.01,), 0.125, (0, 0, 0), False),
        Body(f"{s}_thigh", f"{s}_hip2", "box", (0.07, 0.07, 0.14), 0.275, (0, 0.01, -0.04), True),
        Body(
            f"{s}_shank", f"{s}_thigh", "box", (0.08, 0.07, 0.11), 0.225, (0, 0.005, -0.125), True
        ),
        Body(f"{s}_ankle", f"{s}_shank", "sphere", (0.01,), 0.125, (0, -0.01, -0.055), False),
        Body(f"{s}_foot", f"{s}_ankle", "box", foot_size, 0.200, foot_at, True),
    ]
    joints = [
        Joint(f"{s}lj1", "torso", f"{s}_hip1", (-0.7071, 0, lr * 0.7071), (0, 0, 0), (-90, 1)),
        Joint(
            f"{s}lj2",
            f"{s}_hip1",
            f"{s}_hip2",
            (0, 1, 0),
            (0, 0, 0),
            (-45, 25) if right else (-25, 45),
        ),
        Joint(f"{s}lj3", f"{s}_hip2", f"{s}_thigh", (1, 0, 0), (0, -0.01, 0.04), (-25, 100)),
        Joint(f"{s}lj4", f"{s}_thigh", f"{s}_shank", (1, 0, 0), (0, -0.01, 0.045), (-130, 1)),
        Joint(f"{s}lj5", f"{s}_shank", f"{s}_ankle", (1, 0, 0), (0, 0, 0), (-45, 75)),
        Joint(
            f"{s}lj6",
            f"{s}_ankle",
            f"{s}_foot",
            (0, 1, 0),
            (0, -0.03, 0.035),
            (-25, 45) if right else (-45, 25),
        ),
    ]
    return bodies, joints


def robot_tables(foot: str = "2012") -> tuple[list[Body], list[Joint]]:
    """All bodies and joints, joints in the server's perceptor order (``foot``: the era)."""
    bodies: list[Body] = []
    joints: list[Joint] = []
    legs = (leg_tables("l", foot), leg_tables("r", foot))
    for b, j in (head_tables(), arm_tables("l"), arm_tables("r"), *legs):
        bodies += b
        joints += j
    return bodies, joints


def to_urdf(v: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """Server (x right, y forward, z up) -> URDF (x forward, y left, z up)."""
    x, y, z = (float(c) for c in v)
    return np.array([y, -x, z])


def urdf_size(shape: str, size: tuple[float, ...]) -> tuple[float, ...]:
    """Shape size in the URDF frame: a box's x and y extents swap."""
    if shape == "box":
        sx, sy, sz = size
        return (sy, sx, sz)
    return size


def inertia_diag(shape: str, size: tuple[float, ...], mass: float) -> np.ndarray:
    """Principal moments (ixx, iyy, izz) of a solid shape, URDF-frame size."""
    if shape == "box":
        a, b, c = size
        return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    if shape == "sphere":
        (r,) = size
        return np.full(3, 0.4 * mass * r * r)
    if shape == "capsule":
        # Cylinder of length L plus two hemispheres (ODE's dMassSetCapsule),
        # axis along z; the mass splits between the parts by volume.
        r, length = size
        v_cyl = math.pi * r * r * length
        v_caps = 4.0 / 3.0 * math.pi * r**3
        m_cyl = mass * v_cyl / (v_cyl + v_caps)
        m_caps = mass - m_cyl
        transverse = m_cyl * (0.25 * r * r + length * length / 12.0) + m_caps * (
            0.4 * r * r + 0.375 * r * length + 0.25 * length * length
        )
        axial = (0.5 * m_cyl + 0.4 * m_caps) * r * r
        return np.array([transverse, transverse, axial])
    raise ValueError(f"unknown shape {shape!r}")


def fmt(v: float) -> str:
    """A length or axis component: rounded so float noise never shows."""
    r = round(float(v), 12)
    return f"{r + 0.0:.12g}"  # + 0.0 turns -0.0 into 0.0


def fmt_vec(v: np.ndarray | tuple[float, ...]) -> str:
    """Space-separated components."""
    return " ".join(fmt(c) for c in v)


# Simple colours so TinyRenderer images read as a robot: white shell, left
# limbs blue, right limbs red, the mass-only parts dark grey.
MATERIALS = {
    "shell": (0.92, 0.92, 0.92, 1.0),
    "left": (0.25, 0.45, 0.85, 1.0),
    "right": (0.85, 0.3, 0.25, 1.0),
    "joint": (0.2, 0.2, 0.2, 1.0),
}


def material_of(body: Body) -> str:
    """The colour name of a body."""
    if not body.collides:
        return "joint"
    if body.name.startswith("l_"):
        return "left"
    if body.name.startswith("r_"):
        return "right"
    return "shell"


def geometry_xml(shape: str, size: tuple[float, ...]) -> str:
    """A ``<geometry>`` element; the capsule is handled by the caller."""
    if shape == "box":
        return f'<geometry><box size="{fmt_vec(size)}"/></geometry>'
    if shape == "sphere":
        return f'<geometry><sphere radius="{fmt(size[0])}"/></geometry>'
    raise ValueError(f"no single geometry for {shape!r}")


def link_xml(body: Body, centre: np.ndarray) -> list[str]:
    """The ``<link>`` lines; ``centre`` is the body centre in the link frame."""
    size = urdf_size(body.shape, body.size)
    ixx, iyy, izz = inertia_diag(body.shape, size, body.mass)
    origin = f'<origin xyz="{fmt_vec(centre)}" rpy="0 0 0"/>'
    mat = f'<material name="{material_of(body)}"/>'
    lines = [
        f'  <link name="{body.name}">',
        "    <inertial>",
        f"      {origin}",
        f'      <mass value="{fmt(body.mass)}"/>',
        f'      <inertia ixx="{ixx:.8g}" ixy="0" ixz="0" iyy="{iyy:.8g}" iyz="0" izz="{izz:.8g}"/>',
        "    </inertial>",
    ]
    if body.shape == "capsule":
        # URDF has no standard capsule: draw a cylinder and its two caps.
        r, length = size
        for dz, geom in (
            (0.0, f'<cylinder radius="{fmt(r)}" length="{fmt(length)}"/>'),
            (length / 2, f'<sphere radius="{fmt(r)}"/>'),
            (-length / 2, f'<sphere radius="{fmt(r)}"/>'),
        ):
            part = centre + np.array([0.0, 0.0, dz])
            lines += [
                "    <visual>",
                f'      <origin xyz="{fmt_vec(part)}" rpy="0 0 0"/>',
                f"      <geometry>{geom}</geometry>",
                f"      {mat}",
                "    </visual>",
            ]
    else:
        geom = geometry_xml(body.shape, size)
        lines += ["    <visual>", f"      {origin}", f"      {geom}", f"      {mat}"]
        lines.append("    </visual>")
        if body.collides:
            lines += ["    <collision>", f"      {origin}", f"      {geom}", "    </collision>"]
    lines.append("  </link>")
    return lines


def joint_xml(joint: Joint, origin: np.ndarray) -> list[str]:
    """The ``<joint>`` lines; ``origin`` is the anchor in the parent link frame."""
    axis = joint_axis(joint)
    lo, hi = joint_limits(joint)
    return [
        f'  <joint name="{joint.name}" type="revolute">',
        f'    <parent link="{joint.parent}"/>',
        f'    <child link="{joint.child}"/>',
        f'    <origin xyz="{fmt_vec(origin)}" rpy="0 0 0"/>',
        f'    <axis xyz="{fmt_vec(axis)}"/>',
        f'    <limit lower="{fmt(lo)}" upper="{fmt(hi)}" effort="{fmt(EFFORT_LIMIT)}"'
        f' velocity="{fmt(VELOCITY_LIMIT)}"/>',
        "  </joint>",
    ]


HEADER = """\
<?xml version="1.0"?>
<!--
  The RoboCup 3D (SimSpark) Nao, standard robot ("type 0"): box, sphere and
  capsule bodies with the server's masses and hinge layout.
  GENERATED by urdf/generate_nao_urdf.py from the tables in docs/reference/simspark_nao.md
  (SimSpark rsg/agent/nao/*.rsg); do not edit by hand, rerun the script.

  Frames: URDF x forward, y left, z up. Server positions and hinge axes
  (x right, y forward, z up) are converted as (x_s, y_s, z_s) -> (y_s, -x_s, z_s),
  so left bodies are at +y. Each joint axis is the converted server axis and
  angles follow the right-hand rule about it: every joint keeps the server's
  positive direction (e.g. +hip pitch and +shoulder pitch swing the limb
  forward/up, a negative knee angle bends the shank backward, +left hip roll
  moves the left leg outward to +y).
  Each link frame sits at its joint's anchor; torso's frame is the torso box
  centre. velocity = 351.77 deg/s (server limit); effort = 10 N m is a
  placeholder (the environment applies its own torque limit).
  Only torso, head, upper/lower arms, thighs, shanks and feet collide; the
  small spheres and the neck carry mass only.
-->
"""


class Layout(NamedTuple):
    """The tables with every body centre and link frame origin (server frame)."""

    bodies: list[Body]
    joints: list[Joint]
    centre: dict[str, np.ndarray]  # body centre, server frame, torso centre at 0
    frame: dict[str, np.ndarray]  # link frame origin, server frame

    def centre_in_link(self, body: str) -> np.ndarray:
        """The body centre in its link frame (URDF frame)."""
        return to_urdf(self.centre[body] - self.frame[body])

    def joint_origin(self, joint: Joint) -> np.ndarray:
        """The joint anchor (child link frame origin) in the parent link frame (URDF frame)."""
        return to_urdf(self.frame[joint.child] - self.frame[joint.parent])


def layout(foot: str = "2012") -> Layout:
    """Body centres and link frames from the tables (the one place they are computed)."""
    bodies, joints = robot_tables(foot)

    # Body centres in the server frame: child centre = parent centre + offset.
    centre: dict[str, np.ndarray] = {}
    for b in bodies:  # parents precede children in the tables
        base = centre[b.parent] if b.parent else np.zeros(3)
        centre[b.name] = base + np.asarray(b.offset, dtype=float)

    # Link frame origins (server frame): the joint anchor, torso at its centre.
    frame: dict[str, np.ndarray] = {"torso": centre["torso"]}
    for j in joints:
        frame[j.child] = centre[j.child] + np.asarray(j.anchor, dtype=float)
    return Layout(bodies, joints, centre, frame)


def joint_axis(joint: Joint) -> np.ndarray:
    """The unit joint axis in the URDF frame (the table's 0.7071 is rounded)."""
    axis = to_urdf(joint.axis)
    return axis / np.linalg.norm(axis)


def joint_limits(joint: Joint) -> tuple[float, float]:
    """The joint range in radians."""
    lo, hi = (math.radians(d) for d in joint.limits_deg)
    return lo, hi


def build_urdf(foot: str = "2012") -> str:
    """The URDF text, deterministic (``foot``: the era of :data:`FEET_BY_ERA`)."""
    lay = layout(foot)
    bodies, joints = lay.bodies, lay.joints
    by_name = {b.name: b for b in bodies}

    lines = [HEADER.rstrip("\n"), '<robot name="nao_simspark">']
    for name, rgba in MATERIALS.items():
        lines.append(f'  <material name="{name}"><color rgba="{fmt_vec(rgba)}"/></material>')
    for b in bodies:
        lines += link_xml(by_name[b.name], lay.centre_in_link(b.name))
    for j in joints:
        lines += joint_xml(j, lay.joint_origin(j))
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------- MJCF


def fmt_full(v: float) -> str:
    """A number with full double precision (shortest repr), ``-0.0`` and ``x.0`` as ints."""
    x = float(v) + 0.0  # + 0.0 turns -0.0 into 0.0
    if not math.isfinite(x):
        raise ValueError(f"not a finite number: {v!r}")
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def fmt_full_vec(v: np.ndarray | tuple[float, ...]) -> str:
    """Space-separated components, full precision."""
    return " ".join(fmt_full(c) for c in v)


def fmt_len(v: float) -> str:
    """A length: exactly the URDF's value (:func:`fmt` strips the float noise of the
    table sums), so MuJoCo and PyBullet parse the same double."""
    return fmt_full(float(fmt(v)))


def fmt_len_vec(v: np.ndarray | tuple[float, ...]) -> str:
    """Space-separated lengths, see :func:`fmt_len`."""
    return " ".join(fmt_len(c) for c in v)


def mjcf_geom(body: Body, centre: np.ndarray, indent: str) -> str:
    """The body's one geom: its collision shape, or a visual-only one if it does not collide."""
    size = urdf_size(body.shape, body.size)
    if body.shape == "box":
        shape = f'type="box" size="{fmt_len_vec(np.asarray(size) / 2)}"'  # half extents
    elif body.shape == "sphere":
        shape = f'type="sphere" size="{fmt_len(size[0])}"'
    elif body.shape == "capsule":  # along z; MuJoCo's size is radius, half cylinder length
        r, length = size
        shape = f'type="capsule" size="{fmt_len(r)} {fmt_len(length / 2)}"'
    else:
        raise ValueError(f"unknown shape {body.shape!r}")
    where = f'pos="{fmt_len_vec(centre)}" rgba="{fmt_full_vec(MATERIALS[material_of(body)])}"'
    if body.collides:
        return f'{indent}<geom name="{body.name}" {shape} {where}/>'
    return (
        f'{indent}<geom name="{body.name}_visual" {shape} {where}'
        ' contype="0" conaffinity="0" group="1"/>'
    )


def sole_site(body: Body, centre: np.ndarray, indent: str) -> str:
    """A touch-sensor site box covering the whole foot box, ``SOLE_MARGIN`` larger per side."""
    half = np.asarray(urdf_size(body.shape, body.size)) / 2 + SOLE_MARGIN
    name = body.name.replace("_foot", "_sole")
    return (
        f'{indent}<site name="{name}" type="box" size="{fmt_len_vec(half)}"'
        f' pos="{fmt_len_vec(centre)}" rgba="0.2 0.8 0.2 0.3" group="3"/>'
    )


FEET = ("l_foot", "r_foot")


def ancestors(bodies: list[Body]) -> dict[str, list[str]]:
    """Every body's ancestors, nearest first."""
    parent = {b.name: b.parent for b in bodies}
    out: dict[str, list[str]] = {}
    for b in bodies:
        chain, p = [], b.parent
        while p is not None:
            chain.append(p)
            p = parent[p]
        out[b.name] = chain
    return out


def excluded_pairs(bodies: list[Body]) -> list[tuple[str, str]]:
    """(ancestor, descendant) pairs, both colliding, that are not parent and child.

    PyBullet's ``URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS`` never lets a link touch
    any of its ancestors; MuJoCo already filters parent-child bodies (``filterparent``),
    so these are the pairs its ``<contact><exclude>`` must add to match.
    """
    collides = {b.name for b in bodies if b.collides}
    anc = ancestors(bodies)
    pairs = []
    for b in bodies:
        if b.name not in collides:
            continue
        for a in reversed(anc[b.name][1:]):  # skip the parent; root first
            if a in collides:
                pairs.append((a, b.name))
    return pairs


MJCF_HEADER = """\
<!--
  The RoboCup 3D (SimSpark) Nao, standard robot ("type 0"), for MuJoCo.
  GENERATED by urdf/generate_nao_urdf.py from the same tables and conversion as
  nao.urdf (docs/reference/simspark_nao.md, SimSpark rsg/agent/nao/*.rsg);
  do not edit by hand, rerun the script.

  Frames, bodies, masses, inertias, joint axes and limits are the URDF's: every
  body frame is the URDF link frame (at its joint's anchor; torso at the torso box
  centre), torso is the floating base (freejoint "root"), and inertials are the
  exact doubles (the URDF prints 8 significant digits). Collision geoms exist only
  on the bodies that collide in the server; the others carry a visual geom
  (group 1, no contacts) that adds no mass since every body has an inertial.
  Motors are velocity actuators (a damper kv (u - qd) clipped to +-effort), one
  per hinge in the server's perceptor order. No floor: the binding adds the ground.
-->
"""


def build_mjcf(foot: str = "2012") -> str:
    """The MJCF text, deterministic (``foot``: the era of :data:`FEET_BY_ERA`)."""
    lay = layout(foot)
    bodies, joints = lay.bodies, lay.joints
    joint_to = {j.child: j for j in joints}
    children: dict[str, list[Body]] = {b.name: [] for b in bodies}
    for b in bodies:
        if b.parent is not None:
            children[b.parent].append(b)

    def body_lines(b: Body, depth: int) -> list[str]:
        ind = "  " * depth
        inner = ind + "  "
        centre = lay.centre_in_link(b.name)
        ixx, iyy, izz = inertia_diag(b.shape, urdf_size(b.shape, b.size), b.mass)
        if b.parent is None:
            out = [f'{ind}<body name="{b.name}" pos="0 0 0">', f'{inner}<freejoint name="root"/>']
        else:
            j = joint_to[b.name]
            lo, hi = joint_limits(j)
            out = [
                f'{ind}<body name="{b.name}" pos="{fmt_len_vec(lay.joint_origin(j))}">',
                f'{inner}<joint name="{j.name}" type="hinge" axis="{fmt_full_vec(joint_axis(j))}"'
                f' range="{fmt_full(lo)} {fmt_full(hi)}"/>',
            ]
        out.append(
            f'{inner}<inertial pos="{fmt_len_vec(centre)}" mass="{fmt_full(b.mass)}"'
            f' diaginertia="{fmt_full_vec((ixx, iyy, izz))}"/>'
        )
        out.append(mjcf_geom(b, centre, inner))
        if b.name in FEET:
            out.append(sole_site(b, centre, inner))
        for c in children[b.name]:
            out += body_lines(c, depth + 1)
        out.append(f"{ind}</body>")
        return out

    roots = [b for b in bodies if b.parent is None]
    lines = [MJCF_HEADER.rstrip("\n"), '<mujoco model="nao_simspark">']
    lines += [
        '  <compiler angle="radian" autolimits="true"/>',
        '  <option timestep="0.005" integrator="implicitfast" solver="Newton"/>',
        "  <default>",
        f'    <joint armature="{fmt_full(JOINT_ARMATURE)}"/>',
        '    <geom condim="3" friction="1 0.005 0.0001"/>',
        "  </default>",
        "  <worldbody>",
    ]
    for r in roots:
        lines += body_lines(r, 2)
    lines += [
        "  </worldbody>",
        "  <contact>",
        "    <!--",
        "      PyBullet's URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS: no link collides",
        "      with any of its ancestors. MuJoCo already filters parent-child bodies, so",
        "      every other ancestor-descendant pair of colliding bodies is excluded here.",
        "    -->",
    ]
    for a, d in excluded_pairs(bodies):
        lines.append(f'    <exclude body1="{a}" body2="{d}"/>')
    lines += [
        "  </contact>",
        "  <sensor>",
    ]
    for foot in FEET:
        side = foot.split("_")[0]
        lines.append(f'    <touch name="{side}_foot_touch" site="{side}_sole"/>')
    lines += ["  </sensor>", "  <actuator>"]
    force = f"{fmt_full(-EFFORT_LIMIT)} {fmt_full(EFFORT_LIMIT)}"
    for j in joints:
        lines.append(
            f'    <velocity name="{j.name}" joint="{j.name}" kv="{fmt_full(MOTOR_KV)}"'
            f' forcerange="{force}"/>'
        )
    lines += ["  </actuator>", "</mujoco>"]
    return "\n".join(lines) + "\n"


def main(out_dir: Path | str | None = None) -> None:
    """Write each era's ``.urdf`` and ``.xml`` (``nao``, ``nao_2008``) into ``out_dir``.

    Default: next to this script.
    """
    folder = URDF_PATH.parent if out_dir is None else Path(out_dir)
    for foot, stem in MODEL_STEMS.items():
        urdf_path, mjcf_path = folder / f"{stem}.urdf", folder / f"{stem}.xml"
        urdf_path.write_text(build_urdf(foot), encoding="utf-8")
        mjcf_path.write_text(build_mjcf(foot), encoding="utf-8")
        bodies, _ = robot_tables(foot)
        mass = sum(b.mass for b in bodies)
        print(f"wrote {urdf_path} and {mjcf_path} (total mass {mass:.4f} kg)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", nargs="?", default=None, help="default: urdf/")
    main(parser.parse_args().out_dir)
