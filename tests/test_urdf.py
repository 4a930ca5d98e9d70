"""Tests of ``urdf/nao.urdf`` against the SimSpark Nao reference tables.

Expected values are copied from ``docs/reference/simspark_nao.md`` (server frame: x right,
y forward, z up; degrees) and are deliberately not imported from the
generator, so a mistake in the generator's tables shows up here.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
import importlib.util
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pybullet as p
import pytest

REPO = Path(__file__).resolve().parents[1]
URDF = REPO / "urdf" / "nao.urdf"
GENERATOR = REPO / "urdf" / "generate_nao_urdf.py"

JOINTS = (
    ["hj1", "hj2"]
    + [f"laj{i}" for i in range(1, 5)]
    + [f"raj{i}" for i in range(1, 5)]
    + [f"llj{i}" for i in range(1, 7)]
    + [f"rlj{i}" for i in range(1, 7)]
)
LINKS = {
    "torso", "neck", "head",
    "l_shoulder", "l_upperarm", "l_elbow", "l_lowerarm",
    "r_shoulder", "r_upperarm", "r_elbow", "r_lowerarm",
    "l_hip1", "l_hip2", "l_thigh", "l_shank", "l_ankle", "l_foot",
    "r_hip1", "r_hip2", "r_thigh", "r_shank", "r_ankle", "r_foot",
}  # fmt: skip
# Joint suffix -> (parent, child) with "{s}" the side prefix.
CHAIN = {
    "hj1": ("torso", "neck"), "hj2": ("neck", "head"),
    "aj1": ("torso", "{s}_shoulder"), "aj2": ("{s}_shoulder", "{s}_upperarm"),
    "aj3": ("{s}_upperarm", "{s}_elbow"), "aj4": ("{s}_elbow", "{s}_lowerarm"),
    "lj1": ("torso", "{s}_hip1"), "lj2": ("{s}_hip1", "{s}_hip2"),
    "lj3": ("{s}_hip2", "{s}_thigh"), "lj4": ("{s}_thigh", "{s}_shank"),
    "lj5": ("{s}_shank", "{s}_ankle"), "lj6": ("{s}_ankle", "{s}_foot"),
}  # fmt: skip

# Body (side-less name) -> (shape, server-frame size, mass kg, parent,
# centre offset from the parent's centre with x multiplied by LR).
BODIES: dict[str, tuple[str, tuple[float, ...], float, str | None, tuple[float, ...]]] = {
    "torso": ("box", (0.10, 0.10, 0.18), 1.2171, None, (0, 0, 0)),
    "neck": ("capsule", (0.015, 0.08), 0.050, "torso", (0, 0, 0.09)),
    "head": ("sphere", (0.065,), 0.350, "neck", (0, 0, 0.065)),
    "shoulder": ("sphere", (0.01,), 0.070, "torso", (0.098, 0, 0.075)),
    "upperarm": ("box", (0.07, 0.08, 0.06), 0.150, "shoulder", (0.01, 0.02, 0)),
    "elbow": ("sphere", (0.01,), 0.035, "upperarm", (-0.01, 0.07, 0.009)),
    "lowerarm": ("box", (0.05, 0.11, 0.05), 0.200, "elbow", (0, 0.05, 0)),
    "hip1": ("sphere", (0.01,), 0.090, "torso", (0.055, -0.01, -0.115)),
    "hip2": ("sphere", (0.01,), 0.125, "hip1", (0, 0, 0)),
    "thigh": ("box", (0.07, 0.07, 0.14), 0.275, "hip2", (0, 0.01, -0.04)),
    "shank": ("box", (0.08, 0.07, 0.11), 0.225, "thigh", (0, 0.005, -0.125)),
    "ankle": ("sphere", (0.01,), 0.125, "shank", (0, -0.01, -0.055)),
    "foot": ("box", (0.08, 0.16, 0.02), 0.200, "ankle", (0, 0.03, -0.04)),
}
COLLIDING = {"torso", "head", "upperarm", "lowerarm", "thigh", "shank", "foot"}
# Joint suffix -> (min, max) degrees, as (right, left) where they differ.
LIMITS_DEG: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "hj1": ((-120, 120),) * 2, "hj2": ((-45, 45),) * 2,
    "aj1": ((-120, 120),) * 2, "aj2": ((-95, 1), (-1, 95)),
    "aj3": ((-120, 120),) * 2, "aj4": ((-1, 90), (-90, 1)),
    "lj1": ((-90, 1),) * 2, "lj2": ((-45, 25), (-25, 45)),
    "lj3": ((-25, 100),) * 2, "lj4": ((-130, 1),) * 2,
    "lj5": ((-45, 75),) * 2, "lj6": ((-25, 45), (-45, 25)),
}  # fmt: skip
TOTAL_MASS = 4.61


def split(name: str) -> tuple[str, int]:
    """A link name -> (side-less body name, LR: +1 right, -1 left, 0 centre)."""
    if name[:2] in ("l_", "r_"):
        return name[2:], 1 if name[0] == "r" else -1
    return name, 0


def joint_suffix(name: str) -> tuple[str, str]:
    """A joint name -> (side prefix "l"/"r"/"", side-less suffix)."""
    return (name[0], name[1:]) if name[0] in "lr" else ("", name)


def to_urdf(v: tuple[float, ...]) -> np.ndarray:
    """Server (x right, y forward, z up) -> URDF (x forward, y left, z up)."""
    return np.array([v[1], -v[0], v[2]], dtype=float)


def vec(text: str | None) -> np.ndarray:
    """Parse a space-separated vector attribute."""
    assert text is not None
    return np.array([float(c) for c in text.split()])


@pytest.fixture(scope="module")
def root() -> ET.Element:
    """The parsed URDF."""
    return ET.parse(URDF).getroot()


@pytest.fixture(scope="module")
def links(root: ET.Element) -> dict[str, ET.Element]:
    """``<link>`` elements by name."""
    return {e.attrib["name"]: e for e in root.findall("link")}


@pytest.fixture(scope="module")
def joints(root: ET.Element) -> list[ET.Element]:
    """``<joint>`` elements in declared order."""
    return root.findall("joint")


# ---------------------------------------------------------------- structure


def test_joint_names_order_and_type(joints: list[ET.Element]) -> None:
    assert [j.attrib["name"] for j in joints] == JOINTS
    assert len(joints) == 22
    assert all(j.attrib["type"] == "revolute" for j in joints)


def test_link_names(links: dict[str, ET.Element], root: ET.Element) -> None:
    assert set(links) == LINKS
    assert len(root.findall("link")) == len(LINKS)
    children = {j.find("child").attrib["link"] for j in root.findall("joint")}  # type: ignore[union-attr]
    assert LINKS - children == {"torso"}, "torso must be the only root (the base link)"


def test_joint_parents_and_children(joints: list[ET.Element]) -> None:
    for j in joints:
        side, suffix = joint_suffix(j.attrib["name"])
        parent, child = (n.format(s=side) for n in CHAIN[suffix])
        assert j.find("parent").attrib["link"] == parent  # type: ignore[union-attr]
        assert j.find("child").attrib["link"] == child  # type: ignore[union-attr]


# ---------------------------------------------------------- bodies and mass


@pytest.mark.parametrize("name", sorted(LINKS))
def test_mass_and_shape(links: dict[str, ET.Element], name: str) -> None:
    body, _ = split(name)
    shape, size, mass, _, _ = BODIES[body]
    link = links[name]
    assert float(link.find("inertial/mass").attrib["value"]) == pytest.approx(mass, abs=1e-9)  # type: ignore[union-attr]
    visual = link.find("visual/geometry")
    assert visual is not None
    if shape == "box":
        sx, sy, sz = size
        got = vec(visual.find("box").attrib["size"])  # type: ignore[union-attr]
        np.testing.assert_allclose(got, [sy, sx, sz], atol=1e-12)  # x and y swap
    elif shape == "sphere":
        got_r = float(visual.find("sphere").attrib["radius"])  # type: ignore[union-attr]
        assert got_r == pytest.approx(size[0], abs=1e-12)
    else:  # the capsule is drawn as a cylinder with two sphere caps
        cyl = visual.find("cylinder")
        assert cyl is not None
        assert float(cyl.attrib["radius"]) == pytest.approx(size[0], abs=1e-12)
        assert float(cyl.attrib["length"]) == pytest.approx(size[1], abs=1e-12)
    collisions = link.findall("collision")
    if body in COLLIDING:
        assert len(collisions) == 1
        cgeom = collisions[0].find("geometry")
        assert cgeom is not None
        # Same shape and size as the visual (compare the shape elements only).
        assert [(e.tag, e.attrib) for e in cgeom] == [(e.tag, e.attrib) for e in visual]
        corigin = collisions[0].find("origin")
        vorigin = link.find("visual/origin")
        assert corigin is not None and vorigin is not None
        assert corigin.attrib == vorigin.attrib
    else:
        assert collisions == [], f"{name} must carry mass only"
    assert link.find("visual/material") is not None


def test_total_mass(links: dict[str, ET.Element]) -> None:
    total = sum(float(e.find("inertial/mass").attrib["value"]) for e in links.values())  # type: ignore[union-attr]
    assert total == pytest.approx(TOTAL_MASS, abs=0.01)
    expected = sum(BODIES[split(n)[0]][2] for n in LINKS)
    assert total == pytest.approx(expected, abs=1e-9)


def shape_inertia(shape: str, size: tuple[float, ...], mass: float) -> np.ndarray:
    """Principal moments in the URDF frame of a solid shape of server size."""
    if shape == "box":
        sx, sy, sz = size
        a, b, c = sy, sx, sz  # URDF extents along x, y, z
        return mass / 12 * np.array([b**2 + c**2, a**2 + c**2, a**2 + b**2])
    if shape == "sphere":
        return np.full(3, 2 / 5 * mass * size[0] ** 2)
    # Capsule along z: cylinder (length L) plus two hemispheres of radius r,
    # mass shared by volume; caps' centroid 3r/8 beyond the cylinder's ends.
    r, length = size
    v_cyl, v_sph = math.pi * r**2 * length, 4 / 3 * math.pi * r**3
    mc = mass * v_cyl / (v_cyl + v_sph)
    ms = mass - mc
    hemi_own = (2 / 5 - (3 / 8) ** 2) * r**2  # per unit mass, about its centroid
    d = length / 2 + 3 * r / 8
    transverse = mc * (r**2 / 4 + length**2 / 12) + ms * (hemi_own + d**2)
    axial = (mc / 2 + 2 / 5 * ms) * r**2
    return np.array([transverse, transverse, axial])


@pytest.mark.parametrize("name", sorted(LINKS))
def test_inertia_matches_shape(links: dict[str, ET.Element], name: str) -> None:
    shape, size, mass, _, _ = BODIES[split(name)[0]]
    a = links[name].find("inertial/inertia").attrib  # type: ignore[union-attr]
    tensor = np.array(
        [
            [float(a["ixx"]), float(a["ixy"]), float(a["ixz"])],
            [float(a["ixy"]), float(a["iyy"]), float(a["iyz"])],
            [float(a["ixz"]), float(a["iyz"]), float(a["izz"])],
        ]
    )
    np.testing.assert_allclose(tensor, np.diag(shape_inertia(shape, size, mass)), rtol=1e-6)
    eig = np.linalg.eigvalsh(tensor)
    assert np.all(eig > 0)
    # Physically realisable: each moment at most the sum of the other two.
    d = np.diag(tensor)
    assert np.all(d <= d.sum() - d + 1e-15)


# ------------------------------------------------------------------- limits


def test_limits(joints: list[ET.Element]) -> None:
    for j in joints:
        side, suffix = joint_suffix(j.attrib["name"])
        right, left = LIMITS_DEG[suffix]
        lo, hi = left if side == "l" else right
        lim = j.find("limit").attrib  # type: ignore[union-attr]
        assert float(lim["lower"]) == pytest.approx(math.radians(lo), abs=1e-9), j.attrib
        assert float(lim["upper"]) == pytest.approx(math.radians(hi), abs=1e-9), j.attrib
        assert float(lim["velocity"]) == pytest.approx(math.radians(351.77), abs=1e-4)
        assert float(lim["velocity"]) == pytest.approx(6.1395, abs=1e-9)
        assert float(lim["effort"]) == pytest.approx(10.0)


def test_axes_are_converted_server_axes(joints: list[ET.Element]) -> None:
    server = {
        "hj1": (0, 0, 1), "hj2": (1, 0, 0), "aj1": (1, 0, 0), "aj2": (0, 0, 1),
        "aj3": (0, 1, 0), "aj4": (0, 0, 1), "lj2": (0, 1, 0), "lj3": (1, 0, 0),
        "lj4": (1, 0, 0), "lj5": (1, 0, 0), "lj6": (0, 1, 0),
    }  # fmt: skip
    for j in joints:
        side, suffix = joint_suffix(j.attrib["name"])
        lr = 1 if side == "r" else -1
        axis = server.get(suffix, (-0.7071, 0, lr * 0.7071))
        expected = to_urdf(axis) / np.linalg.norm(axis)
        got = vec(j.find("axis").attrib["xyz"])  # type: ignore[union-attr]
        np.testing.assert_allclose(got, expected, atol=1e-9, err_msg=j.attrib["name"])


# ----------------------------------------------------------------- PyBullet

TORSO_HEIGHT = 0.385  # torso centre above the sole, standing straight
TOL = 1e-6  # PyBullet reports link states in single precision (about 5e-9 m off)


@pytest.fixture(scope="module")
def bullet() -> Iterator[tuple[int, int, dict[str, int]]]:
    """(client, robot, link index by name), torso placed with the soles at z=0.

    Free base (a fixed base reports mass 0); nothing is ever stepped.
    """
    cid = p.connect(p.DIRECT)
    try:
        robot = p.loadURDF(
            str(URDF),
            basePosition=[0, 0, TORSO_HEIGHT],
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=cid,
        )
        index = {
            p.getJointInfo(robot, i, physicsClientId=cid)[12].decode(): i
            for i in range(p.getNumJoints(robot, physicsClientId=cid))
        }
        index["torso"] = -1
        yield cid, robot, index
    finally:
        p.disconnect(cid)


def zero_pose(cid: int, robot: int) -> None:
    """Every joint at 0."""
    for i in range(p.getNumJoints(robot, physicsClientId=cid)):
        p.resetJointState(robot, i, 0.0, physicsClientId=cid)


def frame_pos(cid: int, robot: int, link: int) -> np.ndarray:
    """World position of a link's frame (its joint anchor)."""
    if link == -1:
        return np.array(p.getBasePositionAndOrientation(robot, physicsClientId=cid)[0])
    state = p.getLinkState(robot, link, computeForwardKinematics=1, physicsClientId=cid)
    return np.array(state[4])


def com_pos(cid: int, robot: int, link: int) -> np.ndarray:
    """World position of a link's centre of mass (the body centre)."""
    if link == -1:
        return frame_pos(cid, robot, -1)
    state = p.getLinkState(robot, link, computeForwardKinematics=1, physicsClientId=cid)
    return np.array(state[0])


def test_bullet_joint_names_and_order(bullet: tuple[int, int, dict[str, int]]) -> None:
    cid, robot, _ = bullet
    infos = [p.getJointInfo(robot, i, physicsClientId=cid) for i in range(22)]
    assert p.getNumJoints(robot, physicsClientId=cid) == 22
    assert [i[1].decode() for i in infos] == JOINTS
    assert all(i[2] == p.JOINT_REVOLUTE for i in infos)
    assert p.getBodyInfo(robot, physicsClientId=cid)[0].decode() == "torso"


def test_bullet_leg_geometry(bullet: tuple[int, int, dict[str, int]]) -> None:
    cid, robot, index = bullet
    zero_pose(cid, robot)
    for s in "lr":
        hip = frame_pos(cid, robot, index[f"{s}_thigh"])  # lj3 anchor
        knee = frame_pos(cid, robot, index[f"{s}_shank"])  # lj4 anchor
        ankle = frame_pos(cid, robot, index[f"{s}_ankle"])  # lj5 anchor
        foot = index[f"{s}_foot"]
        (shape,) = p.getCollisionShapeData(robot, foot, physicsClientId=cid)
        assert shape[2] == p.GEOM_BOX
        # Collision frame is relative to the inertial (COM) frame, unrotated.
        sole = com_pos(cid, robot, foot)[2] + shape[5][2] - shape[3][2] / 2
        assert hip[2] - knee[2] == pytest.approx(0.120, abs=TOL)
        assert knee[2] - ankle[2] == pytest.approx(0.100, abs=TOL)
        assert ankle[2] - sole == pytest.approx(0.050, abs=TOL)
        assert sole == pytest.approx(0.0, abs=TOL)
        assert hip[2] - sole == pytest.approx(0.27, abs=TOL)
        assert TORSO_HEIGHT - sole == pytest.approx(0.385, abs=TOL)
        # The left leg is at +y, the right at -y, both 0.055 m from the middle.
        assert hip[1] == pytest.approx(0.055 if s == "l" else -0.055, abs=TOL)


def test_bullet_body_centres(bullet: tuple[int, int, dict[str, int]]) -> None:
    """Every body's centre (COM) sits where the reference table puts it."""
    cid, robot, index = bullet
    zero_pose(cid, robot)
    base = np.array([0, 0, TORSO_HEIGHT])
    for name, link in index.items():
        body, lr = split(name)
        centre = np.zeros(3)  # server frame, from the torso centre
        while body is not None:
            _, _, _, parent, (x, y, z) = BODIES[body]
            centre += (lr * x if lr else x, y, z)
            body = parent
        got = com_pos(cid, robot, link)
        np.testing.assert_allclose(got, base + to_urdf(tuple(centre)), atol=TOL, err_msg=name)


def test_bullet_total_mass(
    bullet: tuple[int, int, dict[str, int]], links: dict[str, ET.Element]
) -> None:
    cid, robot, index = bullet
    total = sum(p.getDynamicsInfo(robot, i, physicsClientId=cid)[0] for i in index.values())
    xml_total = sum(float(e.find("inertial/mass").attrib["value"]) for e in links.values())  # type: ignore[union-attr]
    assert total == pytest.approx(xml_total, abs=1e-6)
    assert total == pytest.approx(TOTAL_MASS, abs=0.01)


def moved(
    bullet: tuple[int, int, dict[str, int]], joint: str, angle: float, link: str
) -> np.ndarray:
    """Displacement of a link's COM when one joint goes from 0 to ``angle``."""
    cid, robot, index = bullet
    j = JOINTS.index(joint)
    zero_pose(cid, robot)
    before = com_pos(cid, robot, index[link])
    p.resetJointState(robot, j, angle, physicsClientId=cid)
    after = com_pos(cid, robot, index[link])
    zero_pose(cid, robot)
    return after - before


def test_bullet_directions(bullet: tuple[int, int, dict[str, int]]) -> None:
    # Positive hip pitch swings either foot forward (+x) and up.
    for s in "lr":
        d = moved(bullet, f"{s}lj3", 0.5, f"{s}_foot")
        assert d[0] > 0.05 and d[2] > 0.01
    # Positive shoulder pitch raises the (forward-pointing) hands.
    for s in "lr":
        assert moved(bullet, f"{s}aj1", 0.5, f"{s}_lowerarm")[2] > 0.03
    # Positive left hip roll moves the left foot out to +y; the right one's
    # negative direction moves the right foot out to -y.
    assert moved(bullet, "llj2", 0.3, "l_foot")[1] > 0.05
    assert moved(bullet, "rlj2", -0.3, "r_foot")[1] < -0.05
    # Positive left shoulder roll swings the left arm out (+y).
    assert moved(bullet, "laj2", 0.5, "l_lowerarm")[1] > 0.03
    # Positive ankle pitch lifts the toes (the foot centre is ahead of the axis).
    assert moved(bullet, "llj5", 0.3, "l_foot")[2] > 0.005


def test_bullet_knee_bends_backward(bullet: tuple[int, int, dict[str, int]]) -> None:
    cid, robot, index = bullet
    for s in "lr":
        zero_pose(cid, robot)
        p.resetJointState(robot, JOINTS.index(f"{s}lj4"), -0.5, physicsClientId=cid)
        knee = frame_pos(cid, robot, index[f"{s}_shank"])
        ankle = frame_pos(cid, robot, index[f"{s}_ankle"])
        assert ankle[0] - knee[0] == pytest.approx(-0.100 * math.sin(0.5), abs=1e-6)
    zero_pose(cid, robot)


def test_bullet_axes(bullet: tuple[int, int, dict[str, int]]) -> None:
    cid, robot, _ = bullet
    axis = {
        p.getJointInfo(robot, i, physicsClientId=cid)[1].decode(): np.array(
            p.getJointInfo(robot, i, physicsClientId=cid)[13]
        )
        for i in range(22)
    }
    for s in "lr":
        np.testing.assert_allclose(axis[f"{s}lj3"], [0, -1, 0], atol=TOL)
        np.testing.assert_allclose(axis[f"{s}lj2"], [1, 0, 0], atol=TOL)
    h = math.sqrt(0.5)
    np.testing.assert_allclose(axis["llj1"], [0, h, -h], atol=TOL)
    np.testing.assert_allclose(axis["rlj1"], [0, h, h], atol=TOL)


# ------------------------------------------------------- other parsers, files


def test_yourdfpy_parses() -> None:
    yourdfpy = pytest.importorskip("yourdfpy")
    robot = yourdfpy.URDF.load(str(URDF), build_scene_graph=True, load_meshes=False)
    assert len(robot.actuated_joint_names) == 22
    assert list(robot.actuated_joint_names) == JOINTS
    assert set(robot.link_map) == LINKS
    assert robot.base_link == "torso"


def load_generator() -> ModuleType:
    """Import the generator from its file (``urdf`` need not be importable)."""
    spec = importlib.util.spec_from_file_location("generate_nao_urdf", GENERATOR)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generator_reproduces_committed_file() -> None:
    text = load_generator().build_urdf()
    assert isinstance(text, str)
    assert text == URDF.read_bytes().decode("utf-8"), "rerun python urdf/generate_nao_urdf.py"


def test_packaged_urdf() -> None:
    try:
        importlib.metadata.distribution("nao-walk")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("package nao_walk_env (distribution nao-walk) is not installed")
    resource = importlib.resources.files("nao_walk_env.urdf").joinpath("nao.urdf")
    assert resource.is_file()
