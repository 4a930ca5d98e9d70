"""experiments/simspark/simspark_sim.py: the percept-to-state arithmetic of SimSparkSim on
hand-made percepts and monitor messages (no server), and 1 s of a gait on the real
rcssserver3d when it is built here (skipped otherwise)."""

from __future__ import annotations

import importlib.util
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.sim.base import quat_matrix, roll_pitch

SIMSPARK = Path(__file__).resolve().parents[1] / "experiments" / "simspark"


def _load(name: str, alias: str | None = None):
    """A script of experiments/simspark as a module (compare.py imports simspark_sim by name)."""
    alias = alias or name
    if alias in sys.modules:
        return sys.modules[alias]
    spec = importlib.util.spec_from_file_location(alias, SIMSPARK / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[alias] = mod
    spec.loader.exec_module(mod)
    return mod


ss = _load("simspark_sim")


def _rz(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _slt(rot: np.ndarray, pos: tuple[float, float, float]) -> list[float]:
    """A 4 x 4 pose as the monitor writes it: column-major, translation in 12-14."""
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, pos
    return m.T.reshape(-1).tolist()


def test_joint_angles_are_the_perceptors_in_radians_in_joint_order():
    deg = {name: 10.0 * k for k, name in enumerate(JOINT_NAMES)}
    q = ss.joint_angles_rad(deg)
    assert q == pytest.approx([math.radians(10.0 * k) for k in range(len(JOINT_NAMES))])
    del deg["llj4"]
    with pytest.raises(KeyError):
        ss.joint_angles_rad(deg)


def test_rates_are_the_backward_difference_over_the_cycle():
    assert ss.backward_rates([0.1, -0.2], None) == [0.0, 0.0]
    assert ss.backward_rates([0.1, -0.2], [0.09, -0.1]) == pytest.approx([0.5, -5.0])
    assert ss.backward_rates([1.0], [0.0], dt=0.5) == [2.0]


def test_values_at_the_resolution_the_server_writes_and_reads_them():
    assert ss.percept_value(20.004) == 20.0 and ss.percept_value(-0.126) == -0.13
    assert ss.percept_value(22.5649) == 22.56
    assert ss.effector_value(1.234567) == float(np.float32(1.23457))
    assert ss.effector_value(-6.2) == float(np.float32(-6.2))


def test_quaternion_from_the_monitor_transform():
    rng = np.random.default_rng(3)
    cases = [np.array([0.0, 0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0, 0.0]),  # 180 deg about x
             np.array([0.0, 1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, 1e-9])]
    cases += list(rng.normal(size=(20, 4)))
    for quat in cases:
        quat = quat / np.linalg.norm(quat)
        rot = quat_matrix(tuple(quat))
        m = ss.transform_matrix(_slt(rot, (1.0, -2.0, 0.3)))
        assert m[:3, 3] == pytest.approx([1.0, -2.0, 0.3])
        got = np.array(ss.quat_from_rotation(m[:3, :3]))
        assert got[3] >= 0 and np.linalg.norm(got) == pytest.approx(1.0)
        assert abs(got @ quat) == pytest.approx(1.0, abs=1e-9)  # the same rotation, q or -q


def test_simspark_body_frames_are_a_quarter_turn_from_ours():
    # the beam turns the torso to Rz(-90 deg) facing +x: upright, our identity
    assert ss.urdf_rotation(_rz(-90.0)) == pytest.approx(np.eye(3))
    q = ss.quat_from_rotation(ss.urdf_rotation(_rz(-90.0 + 30.0)))
    assert q == pytest.approx((0.0, 0.0, math.sin(math.radians(15)), math.cos(math.radians(15))))
    # SimSpark's forward (its y) is our x
    assert ss.SIMSPARK_TO_URDF @ [1.0, 0.0, 0.0] == pytest.approx([0.0, 1.0, 0.0])


def test_gyro_is_turned_from_the_torso_frame_to_the_world_in_radians():
    rot = _rz(-90.0)
    w = ss.gyro_world(rot, (90.0, 0.0, 0.0))  # deg/s about SimSpark's torso x (our -y)
    assert w == pytest.approx((0.0, -math.pi / 2, 0.0))
    assert ss.gyro_world(rot, None) == (0.0, 0.0, 0.0)
    tilt = quat_matrix((math.sin(0.2), 0.0, 0.0, math.cos(0.2)))
    gyr = (10.0, -20.0, 30.0)
    assert ss.gyro_world(tilt, gyr) == pytest.approx(tuple(tilt @ np.radians(gyr)))


def test_foot_force_is_the_world_vertical_component_of_the_frp():
    assert ss.foot_vertical_force(_rz(-90.0), (1.0, 2.0, 20.0)) == pytest.approx(20.0)
    assert ss.foot_vertical_force(None, None) == 0.0
    assert ss.foot_vertical_force(None, (3.0, 0.0, 7.0)) == 7.0
    a = 0.3  # a foot rolled 0.3 rad: the force along its sole normal is partly horizontal
    roll = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)],
                     [0.0, math.sin(a), math.cos(a)]])
    assert ss.foot_vertical_force(roll, (0.0, 0.0, 10.0)) == pytest.approx(10.0 * math.cos(a))


def test_lowest_point_of_box_and_sphere_colliders():
    pose = np.eye(4)
    pose[:3, :3], pose[2, 3] = _rz(-90.0), 0.5  # upright in our frame
    assert ss.lowest_point(pose, ("box", (0.05, 0.04, 0.07))) == pytest.approx(0.43)
    assert ss.lowest_point(pose, ("sphere", 0.065)) == pytest.approx(0.435)
    # pitched 90 deg about our y: our x half size (0.05) now points down
    pitched = quat_matrix((0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)))
    pose[:3, :3] = pitched @ ss.SIMSPARK_TO_URDF.T  # SimSpark's frame of that body
    assert ss.lowest_point(pose, ("box", (0.05, 0.04, 0.07))) == pytest.approx(0.45)


def test_urdf_tables_hold_the_limits_masses_and_centred_colliders():
    from nao_walk_env.sim.base import model_path

    t = ss.urdf_tables(model_path("nao.urdf"))
    assert t["low"].shape == t["high"].shape == (22,) and np.all(t["low"] < t["high"])
    assert sum(t["mass"]) == pytest.approx(4.607, abs=0.01)
    assert t["colliders"]["torso"] == [("box", (0.05, 0.05, 0.09))]
    assert t["colliders"]["head"] == [("sphere", 0.065)]
    assert ss.mesh_link("models/lshank0.obj") == "l_shank"
    assert ss.mesh_link("models/naobody0.obj") == "torso"
    assert ss.mesh_link("models/soccerball.obj") is None


def _monitor_message(t: float, torso_z: float, thigh_z: float) -> str:
    """A full scene as the monitor sends it: a field node, then one robot whose torso
    holds its mesh under a mesh-only rotation and whose thigh holds its mesh itself."""
    def slt(rot, pos):
        return "(SLT " + " ".join(f"{v:g}" for v in _slt(rot, pos)) + ")"

    eye, r = np.eye(3), _rz(-90.0)
    return (
        f"((FieldLength 30)(time {t:g})(play_mode 3))(RSG 0 1)("
        f"(nd TRF {slt(eye, (0, 0, 0))}(nd StaticMesh (load models/naosoccerfield.obj)))"
        f"(nd TRF {slt(eye, (0, 0, 0))}"
        f"(nd TRF {slt(r, (-8, 0, torso_z))}"
        f"(nd TRF {slt(_rz(180.0), (0, 0, 0))}(nd StaticMesh (load models/naobody0.obj))))"
        f"(nd TRF {slt(r, (-8, 0.055, thigh_z))}(nd StaticMesh (load models/lthigh.obj)))))"
    )


def test_monitor_snapshots_hold_each_body_pose_by_game_time():
    mon = ss.BodyMonitor.__new__(ss.BodyMonitor)
    mon.reset_state()
    mon._handle(_monitor_message(0.04, 0.365, 0.215))
    mon._handle(_monitor_message(0.06, 0.36, 0.05))
    assert sorted(mon.snapshots) == [2, 3]
    torso = mon.snapshots[2]["torso"]
    assert torso[:3, 3] == pytest.approx([-8.0, 0.0, 0.365])
    # the body's rotation, not the mesh's own quarter turn under it
    assert torso[:3, :3] == pytest.approx(_rz(-90.0))
    assert mon.snapshots[3]["l_thigh"][:3, 3] == pytest.approx([-8.0, 0.055, 0.05])
    assert mon.latest_time == pytest.approx(0.06)
    # the adapter's "other contact": the thigh box (half height 0.07) below the floor
    sim = ss.SimSparkSim.__new__(ss.SimSparkSim)
    sim.ground_z = 0.0
    sim._colliders = {"torso": [("box", (0.05, 0.05, 0.09))],
                      "l_thigh": [("box", (0.035, 0.035, 0.07))]}
    assert not sim.other_contact(mon.snapshots[2])
    assert sim.other_contact(mon.snapshots[3])
    assert not sim.other_contact(None)


def test_what_simspark_cannot_do_says_so():
    sim = ss.SimSparkSim.__new__(ss.SimSparkSim)
    with pytest.raises(NotImplementedError, match="masses"):
        sim.set_mass_scale(np.ones(23))
    sim.set_mass_scale(None)
    with pytest.raises(NotImplementedError, match="friction"):
        sim.set_friction(0.8)
    with pytest.raises(NotImplementedError, match="10"):
        sim.set_torque_limit(5.0)
    with pytest.raises(NotImplementedError, match="flat"):
        sim.set_floor(3)
    with pytest.raises(NotImplementedError, match="push"):
        sim.push((10.0, 0.0, 0.0))
    for kw in ({"terrain": "rough"}, {"substeps": 4}, {"model": "nao_2008"},
               {"torque_limit": 5.0}, {"friction": 1.0}):
        with pytest.raises(NotImplementedError):
            ss.SimSparkSim(start=False, prefix="/nonexistent", **kw)


def test_the_study_walks_every_15th_gait_by_pybullet_distance():
    import json

    compare = _load("compare", "simspark_compare")
    per_gait = json.loads(compare.GAITS_JSON.read_text())["per_gait"]
    assert compare.pick_gaits(per_gait) == list(compare.GAIT_IDS)
    assert [g["name"] for g in compare.load_gaits()[:4]] == ["default", "fast", "rough",
                                                           "rough-ext"]


def test_ode_rests_where_simspark_does_after_the_beam():
    pytest.importorskip("nao_walk_env._ode")
    compare = _load("compare", "simspark_compare")
    sim = compare.ode_place()
    pos, orn, _, _ = sim.base()
    # SimSpark's monitor after the same beam and 42 idle cycles: (-8.00002, 0, 0.383871)
    assert pos[2] == pytest.approx(0.383871, abs=2e-6)
    assert pos[0] == pytest.approx(-8.00002, abs=2e-5)
    assert sim.contacts()[0] + sim.contacts()[1] == pytest.approx(45.2, abs=0.5)
    sim.close()


def _server() -> bool:
    env = os.environ.get("RCSSSERVER3D")
    return os.path.isfile(env) if env else os.path.isfile(
        "/work/simspark/prefix/bin/rcssserver3d")


@pytest.mark.skipif(not _server(), reason="rcssserver3d not built here (or $RCSSSERVER3D)")
def test_one_second_of_the_default_gait_on_the_real_server():
    from nao_walk_env import GAITS, decode
    from nao_walk_env.config import ControllerConfig
    from nao_walk_env.controller import CPGController
    from nao_walk_env.trial import Trial

    sim = ss.SimSparkSim()
    try:
        assert sim.start_info["play_mode"] == "PlayOn"
        assert sim.start_info["max_abs_joint_after_beam_deg"] < 0.05  # the zero pose
        pos, orn, _, _ = sim.base()
        assert pos[0] == pytest.approx(ss.BEAM[0], abs=0.01)
        assert pos[2] == pytest.approx(0.3645, abs=0.002)  # the stance: 0.25 + 0.115 m
        assert max(abs(a) for a in roll_pitch(orn)) < 0.01
        fl, fr, other = sim.contacts()
        assert fl + fr == pytest.approx(45.2, abs=1.0) and not other  # the robot's weight
        params = decode(np.clip(GAITS["default"], -1, 1))
        ctrl = CPGController(params, 0.02, sim.joint_low, sim.joint_high, ControllerConfig())
        trial = Trial(sim, 0.02, 50, 0.2, 0.8, 1.0, 0.1, 0.0)
        trial.reset(ctrl, [])
        while not trial.done:
            trial.cycle()
        stats = trial.stats()
        assert not stats["fell"] and stats["touchdowns_left"] + stats["touchdowns_right"] >= 2
        assert 0.05 < stats["forward_distance_m"] < 0.6
        q, qd = sim.joint_lists()
        assert len(q) == len(qd) == 22 and max(map(abs, qd)) > 0.1  # rates from the angles
    finally:
        sim.close()
    assert sim.proc is None
