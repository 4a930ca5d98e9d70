"""One walking trial, stepped one 20 ms control cycle at a time; shared by both envs.

:class:`Trial` owns the loop of a trial on an already reset :class:`~nao_walk_env.sim.Simulation`:
per :meth:`Trial.cycle` it reads the sensors, runs the controller (optionally
with a policy's residuals), sends the commands, applies a due push, advances
the physics and updates the running totals of the reward terms, the fall and
blow-up detection. ``NaoWalk-v0`` runs all cycles in one ``step()``;
``NaoWalkResidual-v0`` runs one per ``step()``.

Fall rules (checked after every cycle): a physics blow-up (non-finite torso
position or roll rate, or speeds of 50 m/s or rad/s) ends the trial with the
last finite position; otherwise the roll-rate integral is updated and the
robot has fallen when the torso centre is lower than ``fall_height`` above
the ground, tilted beyond ``fall_tilt``, or a body other than the feet touched
the ground (contacts as read at the start of the cycle).

A controller with heading or ankle feedback (extensions beyond the paper,
``CPGController.uses_torso``) also gets the torso IMU of the cycle's start:
the torso's x and z axes as read after the last physics step, and the gyro:
the torso-frame mean angular velocity over the last cycle
(:func:`nao_walk_env.heading.rotation_rate` of the orientations at its ends).
"""

from __future__ import annotations

import math
from typing import Any

from nao_walk_env import cycle_kernel
from nao_walk_env.controller import CPGController
from nao_walk_env.fitness import reward_terms
from nao_walk_env.heading import rotation_rate
from nao_walk_env.pd import motor_pd_gains
from nao_walk_env.sim.base import GRAVITY, Simulation, torso_axes

#: m/s or rad/s: no walking robot gets near; beyond it the physics blew up.
BLOWUP_SPEED = 50.0
#: The signed reward terms, in the order their sum is taken.
TERM_NAMES = ("reward_forward", "reward_drift", "reward_gyro", "reward_fall")


class Trial:
    """The cycle loop of one trial, its running reward terms and its summary.

    :param sim: the simulation (reset by the env before :meth:`reset`).
    :param control_dt: control cycle (s).
    :param n_cycles: cycles of a whole trial.
    :param fall_height: torso centre height (m) below which the robot has fallen.
    :param fall_tilt: torso tilt (rad) beyond which the robot has fallen.
    :param c1: weight of the sideways drift; :param c2: weight of the roll-rate integral (m/rad).
    :param fall_penalty: subtracted (m) when the trial ends in a fall.
    """

    def __init__(
        self,
        sim: Simulation,
        control_dt: float,
        n_cycles: int,
        fall_height: float,
        fall_tilt: float,
        c1: float,
        c2: float,
        fall_penalty: float,
    ) -> None:
        self.sim = sim
        self.dt = float(control_dt)
        self.n_cycles = int(n_cycles)
        self.fall_height = float(fall_height)
        self.cos_fall_tilt = math.cos(float(fall_tilt))
        self.c1, self.c2, self.fall_penalty = float(c1), float(c2), float(fall_penalty)
        self.ctrl: CPGController | None = None
        self.done = True
        self._motor_pd: tuple | None = None
        kernel = cycle_kernel.KERNEL  # compiled if built: the same bits
        self._after_physics = after_physics if kernel is None else kernel.after_physics

    def reset(
        self, ctrl: CPGController, pushes: list[tuple[int, tuple[float, float, float]]]
    ) -> None:
        """Start a trial from the sim's current (reset) state.

        :param ctrl: a fresh controller of the gait.
        :param pushes: ``(cycle index, force in N)`` sorted by cycle.
        """
        self.ctrl = ctrl
        self.pushes = list(pushes)
        # a motor that runs the PD itself gets the paper's gains as its own (pd.motor_pd_gains)
        self._motor_pd = None
        if self.sim.motor == "pd":
            kp, kd, scale = motor_pd_gains(ctrl.p_gain, ctrl.d_gain, self.sim.motor_kv)
            self._motor_pd = (kp, kd, scale.tolist())
        pos0, orn, lin, ang = self.sim.base()
        self.x0, self.y0 = pos0[0], pos0[1]
        self.pos = self.last_finite_pos = pos0
        self.base = (pos0, orn, lin, ang)
        self.axes = torso_axes(orn)  # torso x and z axes in the world, now
        self.gyro = (0.0, 0.0, 0.0)  # torso-frame mean rate of the last cycle (rad/s)
        self.lin_prev = self.lin_now = lin
        self.accel_world = [0.0, 0.0, GRAVITY]  # at rest in the restored settled state
        self.gyro_int = 0.0
        self.fell = self.blowup = False
        self.fall_time: float | None = None
        self.cycles = 0
        self.done = False
        self._sensors: tuple | None = None
        self._issued = [0.0, 0.0, 0.0, 0.0]  # running sums of the increments, TERM_NAMES
        # the settings as after_physics takes them (read per trial: a caller may change them)
        self._consts = (
            self.dt,
            self.sim.ground_z,
            self.fall_height,
            self.cos_fall_tilt,
            self.c1,
            self.c2,
            self.fall_penalty,
            BLOWUP_SPEED,
            GRAVITY,
        )

    def sensors(self) -> tuple[list[float], list[float], float, float, bool]:
        """``(q, qd, left force, right force, other contact)`` now, read once per cycle.

        ``q`` and ``qd`` are lists in :data:`nao_walk_env.joints.JOINT_NAMES` order.
        """
        if self._sensors is None:
            q, qd = self.sim.joint_lists()
            fl, fr, other = self.sim.contacts()
            self._sensors = (q, qd, fl, fr, other)
        return self._sensors

    def cycle(self, residual: list[float] | None = None) -> dict[str, float]:
        """One control cycle; returns the increments of the signed reward terms.

        :param residual: the controller's residual inputs in physical units
            (:data:`nao_walk_env.controller.RESIDUAL_NAMES`, a list of floats), or None.
        :return: ``{"reward_forward", "reward_drift", "reward_gyro",
            "reward_fall"}`` increments of this cycle. Each term's increments are
            the term's total now minus the increments issued before, so their
            running sums track :meth:`terms` to rounding, without drift.
        """
        if self.done:
            raise RuntimeError("the trial is over: reset it first")
        sim, dt = self.sim, self.dt
        k = self.cycles
        q, qd, fl, fr, other = self.sensors()
        ctrl = self.ctrl
        torso = (self.axes[0], self.axes[1], self.gyro) if ctrl.uses_torso else None
        if self._motor_pd is None:
            sim.command(ctrl.step_list(q, qd, (fl > 0.0, fr > 0.0), residual, torso))
        else:
            kp, kd, scale = self._motor_pd
            q_target, rate = ctrl.step_targets(q, qd, (fl > 0.0, fr > 0.0), residual, torso)
            sim.command_pd(q_target, [r * c for r, c in zip(rate, scale, strict=True)], kp, kd)
        if self.pushes and self.pushes[0][0] == k:
            sim.push(self.pushes.pop(0)[1])  # acts during the first substep only
        sim.advance()
        self._sensors = None
        self.cycles = cycles = k + 1
        orn_prev = self.base[1]
        pos, orn, lin, ang = self.base = sim.base()
        if ctrl.uses_torso:
            self.gyro = rotation_rate(orn_prev, orn, dt)
        lin_prev = self.lin_prev = self.lin_now
        self.lin_now = lin
        status, self.axes, self.gyro_int, self.accel_world, pos, self._issued, inc = (
            self._after_physics(
                pos,
                orn,
                lin,
                ang,
                lin_prev,
                self.last_finite_pos,
                self._issued,
                self.gyro_int,
                other,
                self.x0,
                self.y0,
                self._consts,
            )
        )
        if status:
            self.fell = self.done = True
            self.blowup = status == 2
            self.fall_time = cycles * dt
        else:
            self.last_finite_pos = pos
        self.pos = pos
        if cycles >= self.n_cycles:
            self.done = True
        return inc

    def terms(self) -> dict[str, float]:
        """The signed reward terms of the trial so far (NaoWalk-v0's reward at the end)."""
        return reward_terms(
            float(self.pos[0] - self.x0),
            float(self.pos[1] - self.y0),
            float(self.gyro_int),
            self.c1,
            self.c2,
            self.fell,
            self.fall_penalty,
        )

    def stats(self) -> dict[str, Any]:
        """Summary of the trial so far: NaoWalk-v0's info entries besides the reward terms."""
        ctrl = self.ctrl
        sim_time = self.cycles * self.dt
        forward = float(self.pos[0] - self.x0)
        out: dict[str, Any] = {
            "forward_distance_m": forward,
            "sideways_drift_m": float(self.pos[1] - self.y0),
            "gyro_roll_integral_rad": float(self.gyro_int),
            "fell": self.fell,
            "fall_time_s": self.fall_time,
            "physics_blowup": self.blowup,
            "sim_time_s": float(sim_time),
            "touchdowns_left": int(ctrl.touchdowns[0]),
            "touchdowns_right": int(ctrl.touchdowns[1]),
            "touchdown_order": "".join(ctrl.touchdown_order),
            "other_contacts_left": int(ctrl.other_contacts[0]),
            "other_contacts_right": int(ctrl.other_contacts[1]),
            "mean_forward_speed_mps": forward / sim_time if sim_time > 0 else 0.0,
            "final_stride_m": float(ctrl.stride.alpha),
        }
        if ctrl.reflex is not None:
            # the stride reflex (an extension): whether and when it capped the stride
            fired = ctrl.reflex.fired_time_s
            out["reflex_fired"] = fired is not None
            out["reflex_time_s"] = 0.0 if fired is None else float(fired)
            out["reflex_peak_energy"] = float(ctrl.reflex.peak)
            if ctrl.reflex.landing_window is not None:
                out["reflex_by_landing"] = ctrl.reflex.fired_by_landing
                r = ctrl.reflex.landing_range
                out["reflex_landing_range_rad"] = None if r is None else [r[0], r[1]]
        return out


def after_physics(
    pos: tuple,
    orn: tuple,
    lin: tuple,
    ang: tuple,
    lin_prev: tuple,
    last_pos: tuple,
    issued: list[float],
    gyro_int: float,
    other: bool,
    x0: float,
    y0: float,
    consts: tuple[float, ...],
) -> tuple[int, tuple, float, list[float], tuple, list[float], dict[str, float]]:
    """A cycle's bookkeeping after the physics substeps (:meth:`Trial.cycle`'s fall rules).

    The same as ``nao_walk_env._cycle.after_physics``, bit for bit
    (``tests/test_cycle_kernel.py``), which runs instead when built.

    :param pos, orn, lin, ang: the torso's state now (:meth:`Simulation.base`).
    :param lin_prev: its linear velocity a cycle ago.
    :param last_pos: the last finite torso position (kept at a blow-up).
    :param issued: the running sums of the increments so far, in :data:`TERM_NAMES` order.
    :param gyro_int: the roll-rate integral so far (rad).
    :param other: whether a body other than the feet touched the ground.
    :param x0, y0: the start position (m).
    :param consts: ``(dt, ground_z, fall_height, cos_fall_tilt, c1, c2,
        fall_penalty, BLOWUP_SPEED, GRAVITY)``.
    :return: ``(status, (x axis, z axis), gyro_int, accelerometer (world),
        pos kept, issued, increments)``; status 0: going on, 1: fallen, 2: blown up.
    """
    dt, ground_z, fall_height, cos_fall_tilt, c1, c2, fall_penalty, blowup, gravity = consts
    axes = ax, az = torso_axes(orn)
    roll_rate = ang[0] * ax[0] + ang[1] * ax[1] + ang[2] * ax[2]
    status = 0
    if not (
        math.isfinite(pos[2])
        and math.isfinite(roll_rate)
        and abs(lin[0]) + abs(lin[1]) + abs(lin[2]) < blowup
        and abs(roll_rate) < blowup
    ):
        status = 2
        pos = last_pos
    else:
        gyro_int += abs(roll_rate) * dt
        if pos[2] - ground_z < fall_height or az[2] < cos_fall_tilt or other:
            status = 1
    # accelerometer: the torso's acceleration over the last cycle plus gravity
    (a0, a1, a2), (b0, b1, b2) = lin_prev, lin
    accel = [(b0 - a0) / dt, (b1 - a1) / dt, (b2 - a2) / dt + gravity]
    # the increments of reward_terms(...) (inlined: this runs every cycle)
    i0, i1, i2, i3 = issued
    forward = (pos[0] - x0) - i0
    drift = -c1 * abs(pos[1] - y0) - i1
    gyro = -c2 * gyro_int - i2
    fall = (-fall_penalty if status else 0.0) - i3
    increments = {
        "reward_forward": forward,
        "reward_drift": drift,
        "reward_gyro": gyro,
        "reward_fall": fall,
    }
    issued = [i0 + forward, i1 + drift, i2 + gyro, i3 + fall]
    return status, axes, gyro_int, accel, pos, issued, increments
