"""Gaits walked on the real SimSpark and on ``engine="ode"`` with one protocol (issue 27 item 5).

Each gait is one 10 s trial on each engine. Both are deterministic: SimSpark's spread
over repeats is measured here, and ODE's is nil. The trial is the project's own:
:class:`nao_walk_env.trial.Trial` and :class:`nao_walk_env.controller.CPGController`,
glued as ``NaoWalk-v1``'s ``step()`` glues them. The gait vector is clipped to
[-1, 1] and decoded by :func:`nao_walk_env.params.decode`. The controller is built
as ``base_env._start_trial`` builds it, with the joint limits of ``nao.urdf`` and a
gait's ``GAIT_ENV_KWARGS``. The fall rules and reward weights are NaoWalk-v1's
defaults.

The protocol, the same on both engines:

1. Start: the robot is in the zero pose (the pose SimSpark creates it in), the torso
   upright at (-8, 0, 0.4) facing +x, every body at rest. On SimSpark this is a fresh
   server and ``(beam -8 0 0)`` with the beam noise off. On ODE it is ``OdeSim()``
   with its torso set there, the joints set to 0 and the pending commands cleared.
2. The robot drops 1.6 cm, lands and comes to rest: 43 steps with every servo at 0
   (the beam's step, 40 idle cycles, 2 after PlayOn) before the P controller's first
   command acts.
3. 1 s (50 cycles) of ``clip(20 (q0 - q), -6, 6)`` towards
   ``stance_pose(START_HIP_HEIGHT)`` (as ``OdeSim._settle``).
4. The trial: 500 cycles, or fewer if the robot falls. No reset noise, no pushes, a
   flat floor, torque limit 10 N m, friction the engine's own (SimSpark's: no Coulomb
   limit, slip).

Per cycle it records time, torso x, y, z, roll, pitch, left and right foot force
(N) and the fall flag. Per trial: distance (torso x at the end minus at the start,
the env's ``forward_distance_m``), drift, fell, fall time and which rule ended the
trial, mean torso height, the fraction of cycles each foot carries more than 1 N,
the controller's touchdown counts and the mean total foot force.

Two diagnostics go with each gait. ``ode_simspark_sensors`` is the ODE trial again,
with the controller reading and commanding at SimSpark's resolution
(:func:`ode_with_simspark_sensors`). ``replay`` gives SimSpark's own commands to ODE,
open loop (:func:`replay`), and measures how long the two stay together.

    python experiments/simspark/compare.py                      # all 24 gaits, ~3 min
    python experiments/simspark/compare.py --gaits default fast --out /tmp/ss
    python experiments/simspark/compare.py --report-only        # README and figure again

Writes ``summary.json.gz`` (deterministic gzip), ``traces-simspark.csv.gz``, ``traces-ode.csv.gz``,
``height.png`` and the generated part of ``README.md`` into ``docs/results/simspark/``.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
import json
import math
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import nao_walk_env
from nao_walk_env.config import ControllerConfig
from nao_walk_env.controller import CPGController
from nao_walk_env.gaits import GAIT_ENV_KWARGS, GAIT_NAMES, GAITS
from nao_walk_env.joints import JOINT_NAMES
from nao_walk_env.nao_walk_v1 import NaoWalkV1Env
from nao_walk_env.params import decode
from nao_walk_env.robots import stance_pose
from nao_walk_env.sim.base import SETTLE_SECONDS, START_HIP_HEIGHT, roll_pitch, torso_axes
from nao_walk_env.trial import Trial

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import simspark_sim as ss  # noqa: E402 (beside this file)

REPO = HERE.parents[1]
OUT = REPO / "docs" / "results" / "simspark"
#: Every trial's figures and the protocol, gzipped (``docs/`` under 10 MB).
SUMMARY = "summary.json.gz"
GAITS_JSON = REPO / "docs" / "results" / "engines" / "gaits.json"
#: 20 gaits of docs/results/engines/gaits.json (its 308 that are not shipped gaits),
#: spread over distance: sorted by PyBullet distance (the mean of their 2 trials there;
#: ties by id), every 15th from the shortest (:func:`pick_gaits` recomputes them).
GAIT_IDS = (
    31,
    150,
    72,
    42,
    198,
    57,
    61,
    155,
    78,
    36,
    29,
    18,
    303,
    69,
    237,
    250,
    275,
    243,
    217,
    307,
)
#: Gaits walked 3 times on SimSpark (fresh server each time): its determinism.
REPEAT_GAITS = ("default", "id61")
REPEATS = 3
#: A foot carries the robot above this force (N).
LOADED_N = 1.0
#: The keyword defaults of NaoWalk-v1 the trial uses.
ENV_DEFAULTS = {s.name: s.default for s in NaoWalkV1Env.keyword_specs}
TRACE_COLUMNS = ("gait", "run", "cycle", "t", "x", "y", "z", "roll", "pitch", "lf", "rf", "fell")
#: The replay's differences per cycle (cycle 1: the trial's first; <= 0: the P control).
REPLAY_COLUMNS = ("gait", "cycle", "torso_diff_m", "joint_diff_deg", "foot_force_diff_n")
#: Gaits drawn in height.png.
PLOT_GAITS = ("default", "id307", "id61")
#: Gaits drawn in replay.png.
REPLAY_PLOT_GAITS = ("rough", "fast", "default", "id31")
BEGIN, END = "<!-- generated by compare.py: begin -->", "<!-- generated by compare.py: end -->"


# --------------------------------------------------------------------------
# The gaits


def pick_gaits(per_gait: list[dict], n: int = 20, every: int = 15) -> list[int]:
    """Ids of ``n`` gaits of gaits.json, every ``every``-th by PyBullet distance."""
    pool = [g for g in per_gait if not g["source"].startswith("shipped")]

    def dist(g: dict) -> float:
        return float(np.mean([t["distance"] for t in g["pybullet"]]))

    order = sorted(pool, key=lambda g: (dist(g), g["id"]))
    return [g["id"] for g in order[::every][:n]]


def load_gaits(names: list[str] | None = None) -> list[dict]:
    """The gaits: name, normalized vector, controller keywords, where it came from."""
    per_gait = {g["id"]: g for g in json.loads(GAITS_JSON.read_text())["per_gait"]}
    out = []
    for name in GAIT_NAMES:
        out.append(
            {
                "name": name,
                "x": np.asarray(GAITS[name], dtype=float),
                "controller": dict(GAIT_ENV_KWARGS.get(name, {})),
                "source": "shipped",
            }
        )
    for i in GAIT_IDS:
        g = per_gait[i]
        out.append(
            {
                "name": f"id{i}",
                "x": np.asarray(g["x"], dtype=float),
                "controller": {},
                "source": g["source"],
                "pybullet_gaits_json_m": float(np.mean([t["distance"] for t in g["pybullet"]])),
            }
        )
    if names:
        known = {g["name"]: g for g in out}
        missing = [n for n in names if n not in known]
        if missing:
            raise SystemExit(f"unknown gaits {missing}: expected some of {sorted(known)}")
        out = [known[n] for n in names]
    return out


# --------------------------------------------------------------------------
# The start on ODE, as SimSpark's


def ode_place(cls=None, beam: tuple[float, float, float] = ss.BEAM):
    """An ``OdeSim`` (or subclass ``cls``) as SimSpark's beam leaves the robot, then at rest.

    The zero pose with the torso upright at (x, y, 0.4), every body still and no command
    pending. Then the cycles SimSpark runs before its P controller's first command
    acts: the beam's step plus ``IDLE_CYCLES + PLAYON_CYCLES`` (ODE's one-cycle command
    delay adds the last one).
    """
    if cls is None:
        from nao_walk_env.sim.ode_sim import OdeSim as cls
    sim = cls()
    x, y, heading = beam
    half = 0.5 * math.radians(heading)
    sim.w.set_body(
        0, [x, y, ss.BEAM_HEIGHT], [0.0, 0.0, math.sin(half), math.cos(half)], [0.0] * 3, [0.0] * 3
    )
    sim.set_joint_angles(np.zeros(len(JOINT_NAMES)))
    # clear the two command buffers (pending and queued) and the last step's readings,
    # which still hold the constructor's settling: SimSpark's beam leaves every servo at 0
    state = np.frombuffer(sim.w.get_state(), dtype=np.float64).copy()
    state[14 * len(sim.nominal_mass) :] = 0.0
    sim.w.set_state(state.tobytes())
    zero = np.zeros(len(JOINT_NAMES))
    for _ in range(ss.IDLE_CYCLES + ss.PLAYON_CYCLES):
        sim.command(zero)
        sim.advance()
    sim.start_info = {"torso_at_rest": [float(v) for v in sim.base()[0]]}
    return sim


def ode_start(cls=None, beam: tuple[float, float, float] = ss.BEAM):
    """An ``OdeSim`` brought through SimSpark's start (module docstring, steps 1-3)."""
    sim = ode_place(cls, beam)
    q0 = stance_pose(START_HIP_HEIGHT)
    for _ in range(int(round(SETTLE_SECONDS / ss.CYCLE))):
        q, _ = sim.joint_states()
        sim.command(np.clip(ss.SETTLE_GAIN * (q0 - q), -ss.SETTLE_CLIP, ss.SETTLE_CLIP))
        sim.advance()
    sim.start_info["torso_settled"] = [float(v) for v in sim.base()[0]]
    return sim


def ode_with_simspark_sensors():
    """``OdeSim`` read and commanded at SimSpark's resolution (a diagnostic).

    Joint angles as the ``HJ`` percept carries them (float32 degrees with 2 decimals) and
    rates by the backward difference of those; foot forces with 2 decimals; commands
    as the server applies them (5 decimals, then float32). The physics is ``OdeSim``'s.
    """
    from nao_walk_env.sim.ode_sim import OdeSim

    class OdeSimSparkSensors(OdeSim):
        _q_prev: list[float] | None = None

        def _q_percept(self) -> list[float]:
            q, _ = OdeSim.joint_lists(self)
            return [math.radians(ss.percept_value(math.degrees(v))) for v in q]

        def joint_lists(self) -> tuple[list[float], list[float]]:
            q = self._q_percept()
            return q, ss.backward_rates(q, self._q_prev)

        def advance(self, substeps: int | None = None) -> None:
            self._q_prev = self._q_percept()
            OdeSim.advance(self, substeps)

        def contacts(self) -> tuple[float, float, bool]:
            fl, fr, other = OdeSim.contacts(self)
            return ss.percept_value(fl), ss.percept_value(fr), other

        def command(self, velocity) -> None:
            OdeSim.command(self, [ss.effector_value(float(v)) for v in velocity])

    return OdeSimSparkSensors


def replay(log: dict) -> tuple[dict, list[tuple]]:
    """SimSpark's own commands of one start and trial, replayed open loop on ``OdeSim``.

    From the same beam and rest (:func:`ode_place`), ODE gets the very commands the server
    applied, cycle by cycle, and its state is compared with what SimSpark reported: joint
    angles (degrees), torso position, foot forces. Returns the largest differences over the
    1 s P control and how many trial cycles passed before the torsos were 1 mm and 1 cm
    apart (None: never), and per cycle (from the first P control command) the three
    differences.
    """
    sim = ode_place()
    dq, dp, df = [], [], []
    for u, q_s, p_s, f_s in zip(
        log["command"], log["joints_deg"], log["torso"], log["feet"], strict=True
    ):
        sim.command(u)
        sim.advance()
        q, _ = sim.joint_states()
        dq.append(float(np.max(np.abs(np.degrees(q) - np.asarray(q_s)))))
        dp.append(float(np.linalg.norm(np.asarray(sim.base()[0]) - np.asarray(p_s))))
        df.append(float(np.max(np.abs(np.asarray(sim.contacts()[:2]) - np.asarray(f_s)))))
    sim.close()
    n = int(round(SETTLE_SECONDS / ss.CYCLE))
    trial = np.asarray(dp[n:])

    def first(th: float) -> int | None:
        i = np.flatnonzero(trial > th)
        return int(i[0]) + 1 if len(i) else None

    rows = [(k + 1 - n, p, q, f) for k, (p, q, f) in enumerate(zip(dp, dq, df, strict=True))]
    return {
        "settle_max_joint_diff_deg": max(dq[:n]),
        "settle_max_torso_diff_m": max(dp[:n]),
        "settle_max_foot_force_diff_n": max(df[:n]),
        "trial_cycles": len(trial),
        "trial_cycles_to_1mm": first(1e-3),
        "trial_cycles_to_1cm": first(1e-2),
        "trial_end_torso_diff_m": float(trial[-1]) if len(trial) else None,
    }, rows


# --------------------------------------------------------------------------
# One trial


def fall_reason(z: float, orn: tuple, other: bool, blowup: bool) -> str:
    """Which of the env's rules ended a trial (the first that holds, in the rule's order)."""
    if blowup:
        return "blowup"
    if z - 0.0 < ENV_DEFAULTS["fall_height"]:
        return "height"
    if torso_axes(orn)[1][2] < math.cos(ENV_DEFAULTS["fall_tilt"]):
        return "tilt"
    return "other contact" if other else "?"


def walk(sim, gait: dict, record_imu: bool = False) -> tuple[dict, list[tuple], dict]:
    """One trial of ``gait`` from the sim's current (started) state.

    :return: (summary, trace rows without the gait and run columns, extra): ``extra``
        holds, with ``record_imu``, the torso rotations and gyro readings per cycle.
    """
    dt = ENV_DEFAULTS["control_dt"]
    n_cycles = int(round(ENV_DEFAULTS["trial_seconds"] / dt))
    params = decode(np.clip(gait["x"], -1.0, 1.0))
    config = ControllerConfig.from_keywords(gait["controller"])
    ctrl = CPGController(params, dt, sim.joint_low, sim.joint_high, config)
    trial = Trial(
        sim,
        dt,
        n_cycles,
        ENV_DEFAULTS["fall_height"],
        ENV_DEFAULTS["fall_tilt"],
        ENV_DEFAULTS["c1"],
        ENV_DEFAULTS["c2"],
        ENV_DEFAULTS["fall_penalty"],
    )
    trial.reset(ctrl, [])
    rows, imu = [], {"rotation": [], "gyro": []}
    forces = []
    other = sim.contacts()[2]  # what the cycle's fall rule reads: the contacts at its start
    wall = time.perf_counter()
    while not trial.done:
        other_at_start = other
        trial.cycle()
        pos, orn = trial.pos, trial.base[1]
        roll, pitch = roll_pitch(orn)
        fl, fr, other = sim.contacts()
        forces.append((fl, fr))
        rows.append(
            (
                trial.cycles,
                round(trial.cycles * dt, 2),
                pos[0],
                pos[1],
                pos[2],
                roll,
                pitch,
                fl,
                fr,
                int(trial.fell),
            )
        )
        if record_imu:
            snap = sim._snapshot
            imu["rotation"].append(snap["torso"][:3, :3].tolist())
            imu["gyro"].append(list(sim._percept.gyr or (0.0, 0.0, 0.0)))
    wall = time.perf_counter() - wall
    st = trial.stats()
    f = np.asarray(forces)
    z = np.asarray([r[4] for r in rows])
    ax = torso_axes(trial.base[1])[0]
    summary = {
        "distance_m": st["forward_distance_m"],
        "drift_m": st["sideways_drift_m"],
        "fell": bool(st["fell"]),
        "fall_time_s": st["fall_time_s"],
        "fall_reason": fall_reason(trial.pos[2], trial.base[1], other_at_start, trial.blowup)
        if st["fell"]
        else None,
        "cycles": trial.cycles,
        "mean_height_m": float(z.mean()),
        "min_height_m": float(z.min()),
        "loaded_left": float(np.mean(f[:, 0] > LOADED_N)),
        "loaded_right": float(np.mean(f[:, 1] > LOADED_N)),
        "mean_total_force_n": float(f.sum(axis=1).mean()),
        "touchdowns_left": st["touchdowns_left"],
        "touchdowns_right": st["touchdowns_right"],
        "touchdowns": st["touchdowns_left"] + st["touchdowns_right"],
        "final_heading_rad": math.atan2(ax[1], ax[0]),
        "reward": float(sum(trial.terms().values())),
        "wall_s": wall,
    }
    return summary, rows, imu


def timing_check(imu: dict) -> dict:
    """How well each percept's gyro matches the monitor's rotation between cycles.

    Lag 0: the rotation from the previous cycle's paired monitor pose to this cycle's,
    against this cycle's gyro. Lag +-1: shifted by one cycle. Returns the mean and the
    95th percentile of |gyro - rotation rate| (rad/s) and the mean |gyro|.
    """
    rots = [np.asarray(r) for r in imu["rotation"]]
    gyr = np.radians(np.asarray(imu["gyro"]))
    rates = []
    for r0, r1 in zip(rots[:-1], rots[1:], strict=True):
        d = r0.T @ r1
        ang = math.acos(max(-1.0, min(1.0, (np.trace(d) - 1.0) / 2.0)))
        axis = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
        rates.append(axis * (ang / (2.0 * math.sin(ang)) if ang > 1e-12 else 0.5) / ss.CYCLE)
    rates = np.asarray(rates)  # rates[k]: the rotation over cycle k + 1
    out = {}
    for lag in (-1, 0, 1):
        err = []
        for k in range(1, len(gyr)):
            j = k - 1 + lag
            if 0 <= j < len(rates):
                err.append(np.linalg.norm(gyr[k] - rates[j]))
        out[f"lag{lag:+d}"] = {
            "mean_err_rad_s": float(np.mean(err)),
            "p95_err_rad_s": float(np.percentile(err, 95)),
        }
    out["mean_gyro_rad_s"] = float(np.linalg.norm(gyr, axis=1).mean())
    return out


# --------------------------------------------------------------------------
# The study


def spearman(a: list[float], b: list[float]) -> dict:
    from scipy import stats

    r = stats.spearmanr(a, b)
    p = stats.pearsonr(a, b)
    return {
        "n": len(a),
        "spearman_rho": float(r.statistic),
        "spearman_p": float(r.pvalue),
        "pearson_r": float(p.statistic),
    }


def agreement(per_gait: list[dict], other: str = "ode") -> dict:
    """Agreement of SimSpark and ``other`` (``"ode"`` or ``"ode_simspark_sensors"``)."""
    s = [g["simspark"] for g in per_gait]
    o = [g[other] for g in per_gait]

    def mad(key: str) -> float:
        return float(np.mean([abs(a[key] - b[key]) for a, b in zip(s, o, strict=True)]))

    fell = [(a["fell"], b["fell"]) for a, b in zip(s, o, strict=True)]
    out = {
        "distance": spearman([a["distance_m"] for a in s], [b["distance_m"] for b in o]),
        "fell": {
            "agreement": float(np.mean([x == y for x, y in fell])),
            "both": sum(x and y for x, y in fell),
            "neither": sum(not x and not y for x, y in fell),
            "simspark_only": sum(x and not y for x, y in fell),
            "ode_only": sum(y and not x for x, y in fell),
        },
        "mean_abs_diff": {
            k: mad(k)
            for k in ("distance_m", "mean_height_m", "loaded_left", "loaded_right", "touchdowns")
        },
        "mean_diff_simspark_minus_ode": {
            k: float(np.mean([a[k] - b[k] for a, b in zip(s, o, strict=True)]))
            for k in ("distance_m", "mean_height_m", "loaded_left", "loaded_right")
        },
    }
    both = [i for i, (x, y) in enumerate(fell) if not x and not y]
    if len(both) >= 3:
        out["distance_no_fall"] = spearman(
            [s[i]["distance_m"] for i in both], [o[i]["distance_m"] for i in both]
        )
        out["mean_abs_diff_no_fall"] = {
            k: float(np.mean([abs(s[i][k] - o[i][k]) for i in both]))
            for k in ("distance_m", "mean_height_m", "loaded_left", "loaded_right")
        }
    pb = [
        (g["pybullet_gaits_json_m"], g["simspark"]["distance_m"], g[other]["distance_m"])
        for g in per_gait
        if "pybullet_gaits_json_m" in g
    ]
    if len(pb) >= 3 and other == "ode":
        out["vs_pybullet_gaits_json"] = {
            "simspark": spearman([p[0] for p in pb], [p[1] for p in pb]),
            "ode": spearman([p[0] for p in pb], [p[2] for p in pb]),
        }
    return out


def replay_summary(per_gait: list[dict]) -> dict:
    """The open-loop replays over the gaits: the worst settle and the trial cycles to 1 mm."""
    r = [g["replay"] for g in per_gait if g.get("replay")]
    to_mm = [x["trial_cycles_to_1mm"] for x in r]
    reached = sorted(v for v in to_mm if v is not None)
    return {
        "gaits": len(r),
        "settle_max_joint_diff_deg": max(x["settle_max_joint_diff_deg"] for x in r),
        "settle_max_torso_diff_m": max(x["settle_max_torso_diff_m"] for x in r),
        "settle_max_foot_force_diff_n": max(x["settle_max_foot_force_diff_n"] for x in r),
        "trial_cycles_to_1mm": to_mm,
        "trial_cycles_to_1mm_median": float(np.median(reached)) if reached else None,
        "trial_cycles_to_1mm_range": [reached[0], reached[-1]] if reached else None,
        "never_1mm": sum(v is None for v in to_mm),
    }


def repeat_spread(runs: list[dict], traces: list[list[tuple]]) -> dict:
    """Spread of repeated SimSpark trials of one gait: summaries and traces."""
    d = [r["distance_m"] for r in runs]
    h = [r["mean_height_m"] for r in runs]
    n = min(len(t) for t in traces)
    arr = np.asarray([[row[2:7] for row in t[:n]] for t in traces], dtype=float)  # x y z r p
    dev = np.abs(arr - arr[0]).max(axis=(0, 1))
    return {
        "runs": len(runs),
        "distance_m": d,
        "fell": [r["fell"] for r in runs],
        "distance_range_m": float(max(d) - min(d)),
        "mean_height_range_m": float(max(h) - min(h)),
        "trace_cycles_compared": n,
        "trace_max_abs_dev": {
            k: float(v) for k, v in zip(("x", "y", "z", "roll", "pitch"), dev, strict=True)
        },
        "identical": bool(np.all(dev == 0.0)),
    }


def write_csv_gz(path: Path, columns: tuple[str, ...], rows: list) -> None:
    """One compressed CSV (gzip without a timestamp, so a re-run writes the same bytes)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    w.writerows(rows)
    with open(path, "wb") as f, gzip.GzipFile(fileobj=f, mode="wb", mtime=0, filename="") as gz:
        gz.write(buf.getvalue().encode())


def write_traces(path: Path, rows: list[tuple]) -> None:
    """A trial trace file: :data:`TRACE_COLUMNS`, one row per gait, run and cycle."""
    out = []
    for r in rows:
        gait, run, cycle, t, x, y, z, roll, pitch, fl, fr, fell = r
        out.append(
            [
                gait,
                run,
                cycle,
                f"{t:.2f}",
                f"{x:.5f}",
                f"{y:.5f}",
                f"{z:.5f}",
                f"{roll:.4f}",
                f"{pitch:.4f}",
                f"{fl:.2f}",
                f"{fr:.2f}",
                fell,
            ]
        )
    write_csv_gz(path, TRACE_COLUMNS, out)


def read_traces(path: Path) -> list[dict]:
    with gzip.open(path, "rt") as f:
        return list(csv.DictReader(f))


def git_head() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def protocol() -> dict:
    """The protocol both engines walk, as summary.json.gz records it."""
    return {
        "start": {
            "beam": list(ss.BEAM),
            "beam_height_m": ss.BEAM_HEIGHT,
            "pose": "zero",
            "beam_noise": False,
            "idle_cycles": 1 + ss.IDLE_CYCLES + ss.PLAYON_CYCLES,
            "settle": f"clip({ss.SETTLE_GAIN} (stance_pose({START_HIP_HEIGHT}) - q), "
            f"-{ss.SETTLE_CLIP}, {ss.SETTLE_CLIP}) for {SETTLE_SECONDS} s",
        },
        "trial": {
            k: ENV_DEFAULTS[k]
            for k in (
                "trial_seconds",
                "control_dt",
                "fall_height",
                "fall_tilt",
                "c1",
                "c2",
                "fall_penalty",
            )
        },
        "reset_noise": 0.0,
        "pushes": 0,
        "floor": "flat",
        "torque_limit": 10.0,
        "loaded_threshold_n": LOADED_N,
        "simspark": {
            "sync_mode": True,
            "real_time": False,
            "play_mode": "PlayOn",
            "foot_force": "FRP force rotated to the world by the foot's monitor "
            "rotation, vertical component",
            "other_contact": "a non-foot collider below z = 0 in the monitor pose "
            "before the last step",
        },
        "ode": {
            "engine": "nao_walk_env.sim.ode_sim.OdeSim, defaults (SIMSPARK settings, "
            "command_delay 1, friction None)"
        },
    }


def walk_ode(gait: dict, sensors_cls: type) -> tuple[dict, list, dict]:
    """One gait on ``OdeSim`` and on ``OdeSim`` behind SimSpark's sensor resolution."""
    osim = ode_start()
    o_summary, o_rows, _ = walk(osim, gait)
    o_summary["start"] = osim.start_info
    osim.close()
    qsim = ode_start(sensors_cls)
    q_summary, _, _ = walk(qsim, gait)
    q_summary["start"] = qsim.start_info
    qsim.close()
    return o_summary, o_rows, q_summary


def run(gaits: list[dict], out: Path, repeats: int = REPEATS) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    sim = ss.SimSparkSim()
    sensors_cls = ode_with_simspark_sensors()
    per_gait, rows_s, rows_o, rows_r = [], [], [], []
    spreads = {}
    timing = None
    wall0 = time.time()
    try:
        for gait in gaits:
            name = gait["name"]
            n_runs = repeats if name in REPEAT_GAITS else 1
            runs, traces = [], []
            for r in range(n_runs):
                sim.restore()
                start = dict(sim.start_info)
                summary, rows, imu = walk(sim, gait, record_imu=(name == "default" and r == 0))
                summary["start"] = start
                if imu["rotation"]:
                    timing = timing_check(imu)
                if r == 0:
                    replayed, r_rows = replay(sim.log)
                    rows_r += [(name, *row) for row in r_rows]
                runs.append(summary)
                traces.append(rows)
                rows_s += [(name, r, *row) for row in rows]
            if n_runs > 1:
                spreads[name] = repeat_spread(runs, traces)
            o_summary, o_rows, q_summary = walk_ode(gait, sensors_cls)
            rows_o += [(name, 0, *row) for row in o_rows]
            entry = {
                "gait": name,
                "source": gait["source"],
                "x": [float(v) for v in gait["x"]],
                "controller": gait["controller"],
                "simspark": runs[0],
                "ode": o_summary,
                "ode_simspark_sensors": q_summary,
                "replay": replayed,
            }
            if "pybullet_gaits_json_m" in gait:
                entry["pybullet_gaits_json_m"] = gait["pybullet_gaits_json_m"]
            per_gait.append(entry)
            print(
                f"{name:10s} simspark {runs[0]['distance_m']:+.3f} m fell={runs[0]['fell']!s:5s}"
                f" | ode {o_summary['distance_m']:+.3f} m fell={o_summary['fell']!s:5s}"
                f" | ode, SimSpark's sensors {q_summary['distance_m']:+.3f} m "
                f"fell={q_summary['fell']!s:5s} | replay 1 mm after "
                f"{replayed['trial_cycles_to_1mm']} cycles ({time.time() - wall0:.0f} s)",
                flush=True,
            )
    finally:
        sim.close()
    summary = {
        "what": "issue 27 item 5: the same gaits and protocol on SimSpark (rcssserver3d 0.7.0, "
        "93a49852) and on nao-walk's engine='ode'",
        "protocol": protocol(),
        "agreement": agreement(per_gait),
        "agreement_ode_simspark_sensors": agreement(per_gait, "ode_simspark_sensors"),
        "replay": replay_summary(per_gait),
        "simspark_repeats": spreads,
        "timing_check": timing,
        "per_gait": per_gait,
        "env": {
            "nao_walk": nao_walk_env.__version__,
            "git_head": git_head(),
            "python": platform.python_version(),
            "wall_s": time.time() - wall0,
        },
    }
    text = json.dumps(summary, indent=1) + "\n"
    (out / SUMMARY).write_bytes(gzip.compress(text.encode("utf-8"), 9, mtime=0))
    write_traces(out / "traces-simspark.csv.gz", rows_s)
    write_traces(out / "traces-ode.csv.gz", rows_o)
    write_csv_gz(
        out / "traces-replay.csv.gz",
        REPLAY_COLUMNS,
        [(g, c, f"{p:.3g}", f"{q:.3g}", f"{f:.3g}") for g, c, p, q, f in rows_r],
    )
    return summary


# --------------------------------------------------------------------------
# The report


def plot_heights(out: Path, gaits: tuple[str, ...] = PLOT_GAITS) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traces = {e: read_traces(out / f"traces-{e}.csv.gz") for e in ("simspark", "ode")}
    have = [g for g in gaits if any(r["gait"] == g for r in traces["simspark"])]
    if not have:
        return None
    fig, axes = plt.subplots(
        len(have), 1, figsize=(7.0, 1.8 * len(have) + 0.4), sharex=True, squeeze=False
    )
    for ax, g in zip(axes[:, 0], have, strict=True):
        for engine, style in (("simspark", "-"), ("ode", "--")):
            rows = [r for r in traces[engine] if r["gait"] == g and r["run"] == "0"]
            t = [float(r["t"]) for r in rows]
            z = [float(r["z"]) for r in rows]
            ax.plot(t, z, style, lw=1.0, label=engine)
            if rows and rows[-1]["fell"] == "1":
                ax.plot(t[-1], z[-1], "x", color=ax.lines[-1].get_color())
        ax.axhline(ENV_DEFAULTS["fall_height"], color="grey", lw=0.5)
        ax.set_ylabel("torso z (m)")
        ax.set_title(g, fontsize=9, loc="left")
        ax.set_ylim(0.15, 0.40)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    axes[-1, 0].set_xlabel("trial time (s); x: fall")
    fig.tight_layout()
    path = out / "height.png"
    fig.savefig(path, dpi=80, metadata={"Software": None})
    plt.close(fig)
    return path


def plot_replay(out: Path, gaits: tuple[str, ...] = REPLAY_PLOT_GAITS) -> Path | None:
    """The replay's torso distance to SimSpark over the cycles, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = out / "traces-replay.csv.gz"
    if not path.exists():
        return None
    rows = read_traces(path)
    fig, ax = plt.subplots(figsize=(7.0, 2.8))
    for g in gaits:
        pts = [(int(r["cycle"]), float(r["torso_diff_m"])) for r in rows if r["gait"] == g]
        if pts:
            c, d = zip(*pts, strict=True)
            ax.semilogy([v * ss.CYCLE for v in c], np.maximum(d, 1e-7), lw=1.0, label=g)
    ax.axvline(0.0, color="grey", lw=0.5)
    ax.axhline(1e-3, color="grey", lw=0.5, ls=":")
    ax.set_xlabel("time (s) from the trial's start (before 0: the 1 s P control)")
    ax.set_ylabel("|torso ODE - SimSpark| (m)")
    ax.set_ylim(1e-7, 1.0)
    ax.legend(fontsize=8, loc="lower right", ncol=len(gaits))
    ax.set_title("SimSpark's commands replayed open loop on engine='ode'", fontsize=9)
    fig.tight_layout()
    png = out / "replay.png"
    fig.savefig(png, dpi=80, metadata={"Software": None})
    plt.close(fig)
    return png


def _f(v: float, digits: int = 2, signed: bool = False) -> str:
    return f"{v:+.{digits}f}" if signed else f"{v:.{digits}f}"


def _per_gait_lines(summary: dict) -> list[str]:
    """The per-gait table."""
    lines = [
        "",
        "### Per gait",
        "",
        'S: SimSpark, O: `engine="ode"`. Distance (m), fell (fall time s, rule), mean '
        "torso height (m), fraction of cycles each foot carries > 1 N (left/right), "
        "touchdowns (the controller's count).",
        "",
        "| gait | source | distance S | distance O | fell S | fell O | height S | height O "
        "| loaded L/R S | loaded L/R O | touchdowns S/O |",
        "|---|---|---:|---:|---|---|---:|---:|---|---|---|",
    ]

    def fell(r: dict) -> str:
        if not r["fell"]:
            return "no"
        return f"{r['fall_time_s']:.2f} {r['fall_reason']}"

    for g in summary["per_gait"]:
        s, o = g["simspark"], g["ode"]
        lines.append(
            f"| {g['gait']} | {g['source']} | {_f(s['distance_m'], 2, True)} | "
            f"{_f(o['distance_m'], 2, True)} | {fell(s)} | {fell(o)} | "
            f"{_f(s['mean_height_m'], 3)} | {_f(o['mean_height_m'], 3)} | "
            f"{_f(s['loaded_left'])}/{_f(s['loaded_right'])} | "
            f"{_f(o['loaded_left'])}/{_f(o['loaded_right'])} | "
            f"{s['touchdowns']}/{o['touchdowns']} |"
        )
    return lines


def _agreement_lines(summary: dict) -> list[str]:
    """Distance, fall, height and contact agreement."""
    ag = summary["agreement"]
    lines: list[str] = []
    d, fa = ag["distance"], ag["fell"]
    mad, md = ag["mean_abs_diff"], ag["mean_diff_simspark_minus_ode"]
    lines += [
        "",
        "### Agreement",
        "",
        f"- Distance over the {d['n']} gaits: Spearman {d['spearman_rho']:.3f} "
        f"(p = {d['spearman_p']:.1g}), Pearson {d['pearson_r']:.3f}.",
        f"- Fell: the engines agree on {fa['agreement'] * 100:.0f} % of the gaits "
        f"(both fell {fa['both']}, neither {fa['neither']}, SimSpark only "
        f"{fa['simspark_only']}, ODE only {fa['ode_only']}).",
        f"- Mean absolute difference (SimSpark - ODE, mean signed difference in "
        f"brackets): distance {mad['distance_m']:.3f} m ({md['distance_m']:+.3f}), "
        f"mean torso height {mad['mean_height_m'] * 1000:.1f} mm "
        f"({md['mean_height_m'] * 1000:+.1f}), left foot loaded "
        f"{mad['loaded_left']:.3f} ({md['loaded_left']:+.3f}), right "
        f"{mad['loaded_right']:.3f} ({md['loaded_right']:+.3f}), touchdowns "
        f"{mad['touchdowns']:.1f}.",
    ]
    if "distance_no_fall" in ag:
        dn, mn = ag["distance_no_fall"], ag["mean_abs_diff_no_fall"]
        lines.append(
            f"- On the {dn['n']} gaits that fell on neither engine: Spearman "
            f"{dn['spearman_rho']:.3f}; mean absolute difference of distance "
            f"{mn['distance_m']:.3f} m, of mean height {mn['mean_height_m'] * 1000:.1f}"
            f" mm, of loaded fractions {mn['loaded_left']:.3f}/{mn['loaded_right']:.3f}."
        )
    if "vs_pybullet_gaits_json" in ag:
        vp = ag["vs_pybullet_gaits_json"]
        lines.append(
            f"- For context, not this protocol: against PyBullet's distances of "
            f"`docs/results/engines/gaits.json` (2 trials with reset noise each, "
            f"the {vp['simspark']['n']} ids), Spearman SimSpark "
            f"{vp['simspark']['spearman_rho']:.3f}, ODE {vp['ode']['spearman_rho']:.3f}."
        )
    return lines


def _diagnostic_lines(summary: dict) -> list[str]:
    """ODE behind SimSpark's sensors, and the open-loop replay."""
    lines: list[str] = []
    q = summary.get("agreement_ode_simspark_sensors")
    rp = summary.get("replay")
    if q and rp:
        lines += [
            "",
            "### Diagnostics: where the difference comes from",
            "",
            "O*: `OdeSim` behind SimSpark's sensor resolution (joint angles in float32 "
            "degrees with 2 decimals, rates by their backward difference, foot forces "
            "with 2 decimals, commands with 5 decimals then float32), closed loop as "
            "above. Replay: SimSpark's own commands of the same start and trial, "
            "replayed open loop on `OdeSim`; the trial cycles until the two torsos are "
            "1 mm and 1 cm apart (-: not before the trial ended).",
            "",
            "| gait | distance S | distance O | distance O* | fell S/O/O* | replay: 1 mm | 1 cm |",
            "|---|---:|---:|---:|---|---:|---:|",
        ]

        def yn(r: dict) -> str:
            return "y" if r["fell"] else "n"

        def cyc(v) -> str:
            return "-" if v is None else str(v)

        for g in summary["per_gait"]:
            s_, o_, q_, r_ = g["simspark"], g["ode"], g["ode_simspark_sensors"], g["replay"]
            lines.append(
                f"| {g['gait']} | {_f(s_['distance_m'], 2, True)} | "
                f"{_f(o_['distance_m'], 2, True)} | {_f(q_['distance_m'], 2, True)} | "
                f"{yn(s_)}/{yn(o_)}/{yn(q_)} | {cyc(r_['trial_cycles_to_1mm'])} | "
                f"{cyc(r_['trial_cycles_to_1cm'])} |"
            )
        dq, fq = q["distance"], q["fell"]
        lines += [
            "",
            f"- SimSpark against O*: distance Spearman {dq['spearman_rho']:.3f}, "
            f"Pearson {dq['pearson_r']:.3f}; fell agrees on "
            f"{fq['agreement'] * 100:.0f} % (SimSpark only {fq['simspark_only']}, O* only "
            f"{fq['ode_only']}); mean absolute difference of distance "
            f"{q['mean_abs_diff']['distance_m']:.3f} m.",
            f"- Replay, over the 1 s P control of all {rp['gaits']} starts: joint angles "
            f"within {rp['settle_max_joint_diff_deg']:.3f} deg of SimSpark's percepts, "
            f"torso within {rp['settle_max_torso_diff_m'] * 1e6:.0f} um, foot forces "
            f"within {rp['settle_max_foot_force_diff_n']:.2f} N. In the trial the torsos "
            f"part by 1 mm after a median {rp['trial_cycles_to_1mm_median']:.0f} cycles "
            f"(range {rp['trial_cycles_to_1mm_range'][0]}-"
            f"{rp['trial_cycles_to_1mm_range'][1]}; never in {rp['never_1mm']}).",
        ]
    return lines


def _repeat_lines(summary: dict) -> list[str]:
    """SimSpark's repeat spread."""
    lines: list[str] = []
    lines += [
        "",
        "### SimSpark's repeat spread",
        "",
        "Each gait walked 3 times, a fresh server each time:",
        "",
    ]
    for name, sp in summary["simspark_repeats"].items():
        dev = sp["trace_max_abs_dev"]
        dist = ", ".join(f"{v:+.5f}" for v in sp["distance_m"])
        lines.append(
            f"- {name}: distances {dist} m (range {sp['distance_range_m']:.2g} m), fell "
            f"{sp['fell']}; largest deviation from run 0 over {sp['trace_cycles_compared']} "
            f"cycles: x {dev['x']:.2g} m, z {dev['z']:.2g} m, pitch {dev['pitch']:.2g} rad"
            + (" (identical traces)" if sp["identical"] else "")
            + "."
        )
    return lines


def _start_lines(summary: dict) -> list[str]:
    """The timing check and the start on both engines."""
    lines: list[str] = []
    tc = summary.get("timing_check")
    if tc:
        lines += [
            "",
            "### Timing check (default gait on SimSpark)",
            "",
            "|gyro - rotation rate between paired monitor poses| (rad/s; mean |gyro| "
            f"{tc['mean_gyro_rad_s']:.3f}):",
            "",
        ]
        for lag in ("lag-1", "lag+0", "lag+1"):
            lines.append(
                f"- {lag}: mean {tc[lag]['mean_err_rad_s']:.4f}, 95th percentile "
                f"{tc[lag]['p95_err_rad_s']:.4f}"
            )
    st = [g["simspark"]["start"] for g in summary["per_gait"]]
    so = summary["per_gait"][0]["ode"]["start"]
    sq = summary["per_gait"][0].get("ode_simspark_sensors", {}).get("start")
    lines += [
        "",
        "### The start on both engines",
        "",
        f"- Torso at rest after the drop (zero pose): SimSpark z = "
        f"{st[0]['torso_at_rest'][2]:.4f} m, ODE z = {so['torso_at_rest'][2]:.4f} m.",
        f"- After the 1 s P control to the stance pose: SimSpark "
        f"({st[0]['torso_settled'][0]:.5f}, {st[0]['torso_settled'][2]:.5f}) m (x, z), "
        f"ODE ({so['torso_settled'][0]:.5f}, {so['torso_settled'][2]:.5f}) m"
        + (f", O* ({sq['torso_settled'][0]:.5f}, {sq['torso_settled'][2]:.5f}) m." if sq else "."),
        "",
    ]
    return lines


def report(summary: dict) -> str:
    """The generated part of README.md: tables and agreement numbers."""
    lines = [BEGIN]
    for part in (_per_gait_lines, _agreement_lines, _diagnostic_lines, _repeat_lines, _start_lines):
        lines += part(summary)
    return "\n".join(lines + [END])


def write_readme(out: Path, summary: dict) -> None:
    path = out / "README.md"
    body = report(summary)
    if path.exists():
        text = path.read_text()
        if BEGIN in text and END in text:
            head, rest = text.split(BEGIN, 1)
            tail = rest.split(END, 1)[1]
            path.write_text(head + body + tail)
            return
    path.write_text("# SimSpark against engine='ode'\n\n" + body + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gaits", nargs="*", help="gait names (default: all 24)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument(
        "--report-only",
        action="store_true",
        help=f"rewrite README.md's generated part and height.png from {SUMMARY}",
    )
    args = ap.parse_args(argv)
    if args.report_only:
        summary = json.loads(gzip.decompress((args.out / SUMMARY).read_bytes()))
    else:
        summary = run(load_gaits(args.gaits), args.out, args.repeats)
    plot_heights(args.out)
    plot_replay(args.out)
    write_readme(args.out, summary)
    ag = summary["agreement"]
    print(
        json.dumps(
            {"distance": ag["distance"], "fell": ag["fell"], "mean_abs_diff": ag["mean_abs_diff"]},
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
