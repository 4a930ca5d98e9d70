"""``urdf/nao.urdf`` (PyBullet) and ``urdf/nao.xml`` (MuJoCo) are one robot.

Both files come from ``urdf/generate_nao_urdf.py``. These tests load each file in
its own engine and compare what the engines report: bodies, masses, inertias,
joints, forward kinematics over random poses, collision geoms, and the set of
body pairs allowed to collide (PyBullet's ``URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS``
against MuJoCo's parent filter plus ``<exclude>``), each derived from the loaded
model, not from the generator.
"""

from __future__ import annotations

import importlib.util
import itertools
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pybullet as p
import pytest

from nao_walk_env.joints import JOINT_NAMES

mujoco = pytest.importorskip("mujoco", reason="mujoco is not installed (pip install mujoco)")

REPO = Path(__file__).resolve().parents[1]
URDF = REPO / "urdf" / "nao.urdf"
MJCF = REPO / "urdf" / "nao.xml"
GENERATOR = REPO / "urdf" / "generate_nao_urdf.py"

N_BODIES = 23
TOTAL_MASS = 4.6071
N_POSES = 20
#: Link frames: PyBullet's getLinkState reports them rounded to float32 (~1e-7).
FK_TOL = 1e-6
#: COM frames, which PyBullet reports in doubles.
COM_TOL = 1e-9


# ------------------------------------------------------------------ fixtures


def load_generator() -> ModuleType:
    """Import the generator from its file (``urdf`` need not be importable)."""
    spec = importlib.util.spec_from_file_location("generate_nao_urdf_models", GENERATOR)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Bullet:
    """The URDF loaded in a DIRECT PyBullet client, with name lookups."""

    def __init__(self) -> None:
        self.cid = p.connect(p.DIRECT)
        self.body = p.loadURDF(
            str(URDF),
            useFixedBase=False,
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=self.cid,
        )
        n = p.getNumJoints(self.body, physicsClientId=self.cid)
        self.joint_info = [p.getJointInfo(self.body, i, physicsClientId=self.cid) for i in range(n)]
        base = p.getBodyInfo(self.body, physicsClientId=self.cid)[0].decode()
        #: link index -> name; -1 is the base.
        self.link_name = {-1: base} | {i: ji[12].decode() for i, ji in enumerate(self.joint_info)}
        self.link_index = {v: k for k, v in self.link_name.items()}
        self.parent = {i: ji[16] for i, ji in enumerate(self.joint_info)}

    def dynamics(self, link: int) -> tuple:
        return p.getDynamicsInfo(self.body, link, physicsClientId=self.cid)

    def collision(self, link: int) -> tuple:
        return p.getCollisionShapeData(self.body, link, physicsClientId=self.cid)

    def ancestors(self, link: int) -> set[int]:
        out: set[int] = set()
        while link != -1:
            link = self.parent[link]
            out.add(link)
        return out

    def set_pose(self, base_pos: np.ndarray, base_xyzw: np.ndarray, q: np.ndarray) -> None:
        """Put the base link frame (not the base COM) at the pose, joints at ``q``."""
        dyn = self.dynamics(-1)
        com_pos = np.asarray(base_pos) + xyzw_matrix(base_xyzw) @ np.asarray(dyn[3])
        com_wxyz = np.zeros(4)
        mujoco.mju_mulQuat(com_wxyz, xyzw_to_wxyz(base_xyzw), xyzw_to_wxyz(dyn[4]))
        p.resetBasePositionAndOrientation(
            self.body, com_pos, np.roll(com_wxyz, -1), physicsClientId=self.cid
        )
        for i, angle in enumerate(q):
            p.resetJointState(self.body, i, float(angle), physicsClientId=self.cid)

    def com_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a link's inertial (COM) frame, in doubles."""
        if link == -1:
            pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)
        else:
            state = p.getLinkState(
                self.body, link, computeForwardKinematics=True, physicsClientId=self.cid
            )
            pos, orn = state[0], state[1]
        return np.array(pos), xyzw_matrix(orn)

    def link_frame(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a link frame.

        PyBullet reports link frames (getLinkState indices 4, 5) rounded to float32;
        the base's is computed here from its COM frame, in doubles.
        """
        if link == -1:
            com_pos, com_rot = self.com_frame(-1)
            dyn = self.dynamics(-1)
            rot = com_rot @ xyzw_matrix(dyn[4]).T
            return com_pos - rot @ np.asarray(dyn[3]), rot
        state = p.getLinkState(
            self.body, link, computeForwardKinematics=True, physicsClientId=self.cid
        )
        return np.array(state[4]), xyzw_matrix(state[5])


def xyzw_to_wxyz(q: tuple | np.ndarray) -> np.ndarray:
    """PyBullet quaternion (x, y, z, w) -> MuJoCo's (w, x, y, z)."""
    return np.roll(np.asarray(q, dtype=float), 1)


def xyzw_matrix(q: tuple | np.ndarray) -> np.ndarray:
    """Rotation matrix of a PyBullet quaternion, in doubles (PyBullet's
    multiplyTransforms works in float32)."""
    return quat_wxyz_to_matrix(xyzw_to_wxyz(q))


@pytest.fixture(scope="module")
def bullet() -> Iterator[Bullet]:
    sim = Bullet()
    yield sim
    p.disconnect(physicsClientId=sim.cid)


@pytest.fixture(scope="module")
def mj() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(MJCF))


def mj_name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(m, obj, i)


def mj_bodies(m: mujoco.MjModel) -> dict[str, int]:
    """Body name -> id, without the world body."""
    return {mj_name(m, mujoco.mjtObj.mjOBJ_BODY, i): i for i in range(1, m.nbody)}


def mj_hinges(m: mujoco.MjModel) -> list[int]:
    return [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]


def quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(q, dtype=float))
    return mat.reshape(3, 3)


# ----------------------------------------------------------- bodies, joints


def test_same_bodies_masses_inertias(bullet: Bullet, mj: mujoco.MjModel) -> None:
    bodies = mj_bodies(mj)
    assert len(bodies) == N_BODIES
    assert set(bodies) == set(bullet.link_index)
    assert mj_name(mj, mujoco.mjtObj.mjOBJ_BODY, mj.body_parentid[bodies["torso"]]) == "world"
    assert sum(bullet.dynamics(i)[0] for i in bullet.link_name) == pytest.approx(TOTAL_MASS)
    assert float(mj.body_mass[1:].sum()) == pytest.approx(TOTAL_MASS, abs=1e-12)
    for name, b in bodies.items():
        dyn = bullet.dynamics(bullet.link_index[name])
        assert mj.body_mass[b] == pytest.approx(dyn[0], rel=1e-12), name
        # The URDF prints inertias with 8 significant digits; the MJCF has the doubles.
        np.testing.assert_allclose(mj.body_inertia[b], dyn[2], rtol=1e-6, err_msg=name)
        np.testing.assert_allclose(mj.body_ipos[b], dyn[3], atol=1e-12, err_msg=name)
        np.testing.assert_allclose(mj.body_iquat[b], [1, 0, 0, 0], atol=1e-12, err_msg=name)
        np.testing.assert_allclose(dyn[4], [0, 0, 0, 1], atol=1e-12, err_msg=name)


def test_same_joints_axes_limits(bullet: Bullet, mj: mujoco.MjModel) -> None:
    assert mj.njnt == 23
    assert mj.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert mj_name(mj, mujoco.mjtObj.mjOBJ_JOINT, 0) == "root"
    assert mj_name(mj, mujoco.mjtObj.mjOBJ_BODY, mj.jnt_bodyid[0]) == "torso"
    hinges = mj_hinges(mj)
    assert len(hinges) == 22
    mj_names = [mj_name(mj, mujoco.mjtObj.mjOBJ_JOINT, j) for j in hinges]
    pb_names = [ji[1].decode() for ji in bullet.joint_info]
    assert mj_names == pb_names == list(JOINT_NAMES)
    for j, ji in zip(hinges, bullet.joint_info, strict=True):
        name = ji[1].decode()
        assert ji[2] == p.JOINT_REVOLUTE, name
        # Each hinge turns its own body about its frame origin, as in the URDF.
        assert mj_name(mj, mujoco.mjtObj.mjOBJ_BODY, mj.jnt_bodyid[j]) == ji[12].decode()
        np.testing.assert_allclose(mj.jnt_pos[j], 0.0, atol=1e-15, err_msg=name)
        np.testing.assert_allclose(mj.jnt_axis[j], ji[13], atol=1e-9, err_msg=name)
        assert mj.jnt_limited[j], name
        np.testing.assert_allclose(mj.jnt_range[j], (ji[8], ji[9]), atol=1e-9, err_msg=name)


def test_forward_kinematics_agree(bullet: Bullet, mj: mujoco.MjModel) -> None:
    rng = np.random.default_rng(20240607)
    bodies = mj_bodies(mj)
    hinges = mj_hinges(mj)
    lo = np.array([ji[8] for ji in bullet.joint_info])
    hi = np.array([ji[9] for ji in bullet.joint_info])
    data = mujoco.MjData(mj)
    free_adr = mj.jnt_qposadr[0]
    worst = 0.0
    for _ in range(N_POSES):
        pos = rng.uniform(-1.0, 1.0, 3)
        wxyz = rng.normal(size=4)
        wxyz /= np.linalg.norm(wxyz)
        q = rng.uniform(lo, hi)
        bullet.set_pose(pos, np.roll(wxyz, -1), q)  # PyBullet quaternions are x, y, z, w
        data.qpos[free_adr : free_adr + 3] = pos
        data.qpos[free_adr + 3 : free_adr + 7] = wxyz
        data.qpos[mj.jnt_qposadr[hinges]] = q
        mujoco.mj_kinematics(mj, data)
        for name, b in bodies.items():
            pb_pos, pb_rot = bullet.link_frame(bullet.link_index[name])
            mj_rot = quat_wxyz_to_matrix(data.xquat[b])
            err = max(np.abs(pb_pos - data.xpos[b]).max(), np.abs(pb_rot - mj_rot).max())
            worst = max(worst, err)
            assert err < FK_TOL, (name, err)
            # The inertial (COM) frames, which PyBullet reports in doubles.
            com_pos, com_rot = bullet.com_frame(bullet.link_index[name])
            np.testing.assert_allclose(data.xipos[b], com_pos, atol=COM_TOL, err_msg=name)
            np.testing.assert_allclose(
                data.ximat[b].reshape(3, 3), com_rot, atol=COM_TOL, err_msg=name
            )
    assert worst < FK_TOL


# ----------------------------------------------------------------- geoms


def mj_collision_geoms(m: mujoco.MjModel) -> list[int]:
    return [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]


def test_collision_geoms_agree(bullet: Bullet, mj: mujoco.MjModel) -> None:
    """Same colliding bodies; per body one geom, same shape, size and world placement."""
    geoms = mj_collision_geoms(mj)
    by_body = {mj_name(mj, mujoco.mjtObj.mjOBJ_BODY, mj.geom_bodyid[g]): g for g in geoms}
    assert len(by_body) == len(geoms), "one collision geom per body"
    colliding = {name for i, name in bullet.link_name.items() if bullet.collision(i)}
    assert set(by_body) == colliding
    assert len(colliding) == 12

    rng = np.random.default_rng(7)
    lo = np.array([ji[8] for ji in bullet.joint_info])
    hi = np.array([ji[9] for ji in bullet.joint_info])
    q = rng.uniform(lo, hi)
    pos, wxyz = np.array([0.1, -0.2, 0.4]), np.array([0.9, 0.1, -0.3, 0.2])
    wxyz /= np.linalg.norm(wxyz)
    bullet.set_pose(pos, np.roll(wxyz, -1), q)
    data = mujoco.MjData(mj)
    data.qpos[:7] = np.concatenate([pos, wxyz])
    data.qpos[mj.jnt_qposadr[mj_hinges(mj)]] = q
    mujoco.mj_kinematics(mj, data)

    for name, g in by_body.items():
        (shape,) = bullet.collision(bullet.link_index[name])
        geom_type, dims, local_pos, local_orn = shape[2], shape[3], shape[5], shape[6]
        if geom_type == p.GEOM_BOX:
            assert mj.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX, name
            np.testing.assert_allclose(2 * mj.geom_size[g], dims, atol=1e-12, err_msg=name)
        else:
            assert geom_type == p.GEOM_SPHERE, name
            assert mj.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE, name
            assert mj.geom_size[g][0] == pytest.approx(dims[0], abs=1e-12), name
        # PyBullet hangs collision shapes on the COM frame, which it reports in doubles.
        com_pos, com_rot = bullet.com_frame(bullet.link_index[name])
        world_pos = com_pos + com_rot @ np.asarray(local_pos)
        world_rot = com_rot @ xyzw_matrix(local_orn)
        np.testing.assert_allclose(data.geom_xpos[g], world_pos, atol=COM_TOL, err_msg=name)
        np.testing.assert_allclose(
            data.geom_xmat[g].reshape(3, 3), world_rot, atol=COM_TOL, err_msg=name
        )
        assert mj.geom_condim[g] == 3, name
        np.testing.assert_allclose(mj.geom_friction[g], [1, 0.005, 0.0001], err_msg=name)

    # Every other geom is visual only and the model has no floor.
    for g in set(range(mj.ngeom)) - set(geoms):
        assert mj.geom_group[g] == 1
        assert mj.geom_bodyid[g] != 0


def test_self_collision_pairs_agree(bullet: Bullet, mj: mujoco.MjModel) -> None:
    """The body pairs MuJoCo lets collide are those of PyBullet's EXCLUDE_ALL_PARENTS."""
    # PyBullet: all pairs of links with a collision shape, minus ancestor-descendant pairs.
    links = [i for i in bullet.link_name if bullet.collision(i)]
    pb_pairs = {
        frozenset((bullet.link_name[a], bullet.link_name[b]))
        for a, b in itertools.combinations(links, 2)
        if a not in bullet.ancestors(b) and b not in bullet.ancestors(a)
    }

    # MuJoCo: pairs of compatible collision geoms on different bodies, minus the
    # parent filter (parent-child bodies, neither the world) and minus <exclude>.
    excluded = {int(s) for s in mj.exclude_signature[: mj.nexclude]}
    mj_pairs = set()
    for g1, g2 in itertools.combinations(mj_collision_geoms(mj), 2):
        b1, b2 = int(mj.geom_bodyid[g1]), int(mj.geom_bodyid[g2])
        if b1 == b2:
            continue
        if not (
            mj.geom_contype[g1] & mj.geom_conaffinity[g2]
            or mj.geom_contype[g2] & mj.geom_conaffinity[g1]
        ):
            continue
        w1, w2 = int(mj.body_weldid[b1]), int(mj.body_weldid[b2])
        parent1, parent2 = (
            int(mj.body_weldid[mj.body_parentid[w1]]),
            int(mj.body_weldid[mj.body_parentid[w2]]),
        )
        if w1 and w2 and (w1 == parent2 or w2 == parent1):
            continue
        if (min(b1, b2) << 16) + max(b1, b2) in excluded:
            continue
        mj_pairs.add(frozenset(mj_name(mj, mujoco.mjtObj.mjOBJ_BODY, b) for b in (b1, b2)))

    assert mj_pairs == pb_pairs
    assert len(pb_pairs) == 66 - 19  # 12 colliding bodies, 19 ancestor-descendant pairs
    assert not mj.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT


# --------------------------------------------------- sensors, motors, files


def test_foot_touch_sensors(mj: mujoco.MjModel) -> None:
    for side in ("l", "r"):
        sensor = mj.sensor(f"{side}_foot_touch")
        assert sensor.type[0] == mujoco.mjtSensor.mjSENS_TOUCH
        site = mj.site(f"{side}_sole")
        assert sensor.objid[0] == site.id
        foot = mj.body(f"{side}_foot").id
        assert site.bodyid[0] == foot
        assert site.type[0] == mujoco.mjtGeom.mjGEOM_BOX
        (g,) = [i for i in mj_collision_geoms(mj) if mj.geom_bodyid[i] == foot]
        np.testing.assert_allclose(site.pos, mj.geom_pos[g], atol=1e-12)
        margin = site.size - mj.geom_size[g]
        assert np.all(margin >= 0.001) and np.all(margin <= 0.01), margin


def test_velocity_actuators(mj: mujoco.MjModel) -> None:
    gen = load_generator()
    assert mj.nu == len(JOINT_NAMES)
    for a, name in enumerate(JOINT_NAMES):
        act = mj.actuator(a)
        assert act.name == name
        assert act.trntype[0] == mujoco.mjtTrn.mjTRN_JOINT
        assert mj_name(mj, mujoco.mjtObj.mjOBJ_JOINT, act.trnid[0]) == name
        assert act.gainprm[0] == gen.MOTOR_KV
        assert act.biasprm[2] == -gen.MOTOR_KV  # velocity actuator: force = kv (u - qd)
        assert act.forcelimited[0]
        np.testing.assert_array_equal(act.forcerange, [-gen.EFFORT_LIMIT, gen.EFFORT_LIMIT])
        dof = mj.jnt_dofadr[act.trnid[0]]
        assert mj.dof_armature[dof] == gen.JOINT_ARMATURE
    assert mj.opt.timestep == 0.005
    assert mj.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert mj.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON


def test_generator_reproduces_both_files(tmp_path: Path) -> None:
    load_generator().main(tmp_path)
    eras = (URDF, MJCF, URDF.with_name("nao_2008.urdf"), MJCF.with_name("nao_2008.xml"))
    for committed in eras:
        written = (tmp_path / committed.name).read_bytes()
        assert written == committed.read_bytes(), (
            f"rerun python urdf/generate_nao_urdf.py ({committed.name})"
        )
