"""What every engine binding shares: the interface, the robot's start, the floors.

A binding owns one physics world with the Nao on flat or rough ground and
offers the few calls the trial loop and the envs make (:class:`Simulation`).
Nothing above this package knows which engine runs: the envs build a binding
with :func:`nao_walk_env.sim.make_sim` and use only these methods.

The rough floors are defined here, once, as heights on a grid, so both engines
walk the same floor for the same reset seed: :func:`fixed_heights` (an int
``terrain_seed``) and :func:`field_heights` with :func:`field_shifts` (the
per-reset floors: one field shifted by whole cells).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from importlib import resources
from pathlib import Path

import numpy as np

GRAVITY = 9.81
#: Torque limit of every joint motor (N m). SimSpark's files read for this
#: project do not state one; 10 N m is the order of the real Nao's leg
#: actuators at the joint and held the crude reference gait at 5-20 N m.
DEFAULT_TORQUE_LIMIT = 10.0
#: The robot's model files (stem of ``.urdf`` and ``.xml``) by foot era: ``"2012"``,
#: today's 2 cm foot (rcssserver3d 0.6.6 on); ``"2008"``, the paper's era's 3 cm foot
#: (``urdf/generate_nao_urdf.py``, ``FEET_BY_ERA``).
MODEL_STEMS = {"2012": "nao", "2008": "nao_2008"}
#: Hip height (m) of the standing pose a trial starts from.
START_HIP_HEIGHT = 0.25
#: Torso centre above the hip-pitch axis (m) at the stance pose.
TORSO_ABOVE_HIP = 0.115
FOOT_LINKS = ("l_foot", "r_foot")
#: Settling time (s) at construction, in the start pose under a stiff PD.
SETTLE_SECONDS = 1.0

#: Rough terrain: i.i.d. uniform heights on a grid of this cell size (m).
TERRAIN_CELL = 0.05
#: Fixed floors (an int ``terrain_seed``): cells per side of the square field.
TERRAIN_FIXED_CELLS = 256
#: Per-reset floors (``terrain_seed=None``): one precomputed field of this many
#: grid points (x, y), 20 m x 10 m, shifted under the robot by a whole number
#: of cells at every reset so the robot stands on a new patch.
TERRAIN_FIELD_CELLS = (400, 200)
#: Area (m, world frame around the start) every shifted field must cover:
#: x from -2.5 to 7.5, y from -3 to 3.
TERRAIN_COVER = ((-2.5, 7.5), (-3.0, 3.0))
#: Half size (m) of the flat start pad of per-reset floors: a square at the
#: floor's top height the robot stands on at the start, so the one settled
#: start state fits every floor.
TERRAIN_PAD_HALF = 0.15
#: Seed of the precomputed field of per-reset floors.
TERRAIN_FIELD_SEED = 20261215


def model_path(name: str) -> Path:
    """Path of a shipped model file (``nao.urdf`` or ``nao.xml``).

    Installed, it is package data of ``nao_walk_env.urdf`` (setup.cfg maps the
    top-level ``urdf/`` there); run from a source checkout without installing,
    it is ``../../urdf/<name>`` beside this package.
    """
    try:
        path = Path(str(resources.files("nao_walk_env.urdf").joinpath(name)))
    except ModuleNotFoundError:
        path = Path(__file__).resolve().parents[2] / "urdf" / name
    if not path.is_file():
        raise FileNotFoundError(f"{name} not found at {path}: reinstall nao-walk")
    return path


def fixed_heights(seed: int, amplitude: float) -> np.ndarray:
    """The fixed floor of an int ``terrain_seed``: heights (m), indexed ``[y, x]``.

    A square of :data:`TERRAIN_FIXED_CELLS` grid points per side centred on the
    origin, i.i.d. uniform in ``[0, amplitude]``.
    """
    n = TERRAIN_FIXED_CELLS
    return np.random.default_rng(seed).uniform(0.0, amplitude, size=(n, n))


def field_heights(amplitude: float) -> np.ndarray:
    """The field of per-reset floors: heights (m), indexed ``[y, x]`` (200 x 400)."""
    nx, ny = TERRAIN_FIELD_CELLS
    rng = np.random.default_rng(TERRAIN_FIELD_SEED)
    return rng.uniform(0.0, amplitude, size=nx * ny).reshape(ny, nx)  # i.i.d.: layout-free


def field_shifts() -> tuple[tuple[int, int], tuple[int, int]]:
    """``((first x shift, count), (first y shift, count))`` in cells of the per-reset field.

    The whole-cell shifts of the field's centre for which it covers
    :data:`TERRAIN_COVER`; floor ``i`` is shift ``(x0 + i % nx, y0 + i // nx)``.
    """
    nx, ny = TERRAIN_FIELD_CELLS
    half = (0.5 * (nx - 1) * TERRAIN_CELL, 0.5 * (ny - 1) * TERRAIN_CELL)
    shifts = []
    for axis in (0, 1):
        lo_need, hi_need = TERRAIN_COVER[axis]
        k_lo = int(np.ceil((hi_need - half[axis]) / TERRAIN_CELL))
        k_hi = int(np.floor((lo_need + half[axis]) / TERRAIN_CELL))
        shifts.append((k_lo, k_hi - k_lo + 1))
    return shifts[0], shifts[1]


def floor_offset(index: int) -> tuple[float, float]:
    """The field centre's offset (m) of per-reset floor ``index`` (mod the floor count)."""
    (kx0, nx), (ky0, ny) = field_shifts()
    index = int(index) % (nx * ny)
    return round((kx0 + index % nx) * TERRAIN_CELL, 9), round((ky0 + index // nx) * TERRAIN_CELL, 9)


def n_field_floors() -> int:
    """How many per-reset floors the field gives."""
    (_, nx), (_, ny) = field_shifts()
    return nx * ny


def merge_settings(defaults: dict, given: dict | None, engine: str) -> dict:
    """A binding's calibration settings: its defaults with ``given`` laid over them.

    :raises ValueError: a key the binding does not know (the message names its keys).
    """
    unknown = sorted(set(given or ()) - set(defaults))
    if unknown:
        raise ValueError(
            f"unknown {engine} settings {unknown}: expected some of {sorted(defaults)}"
        )
    return {**defaults, **(given or {})}


def torso_axes(orn: tuple[float, float, float, float]) -> tuple[tuple, tuple]:
    """Torso x axis (forward) and z axis (up) in the world from a quaternion (x, y, z, w)."""
    x, y, z, w = orn
    ax = (1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y))
    az = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
    return ax, az


def quat_matrix(orn: tuple[float, float, float, float]) -> np.ndarray:
    """Rotation matrix (3 x 3, body to world) of a quaternion (x, y, z, w).

    Bullet's ``btMatrix3x3::setRotation`` arithmetic (the bits of PyBullet's
    ``getMatrixFromQuaternion``), so observations do not depend on the engine's
    own helpers.
    """
    x, y, z, w = orn
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    return np.array(
        [
            [1.0 - (yy + zz), xy - wz, xz + wy],
            [xy + wz, 1.0 - (xx + zz), yz - wx],
            [xz - wy, yz + wx, 1.0 - (xx + yy)],
        ]
    )


def roll_pitch(orn: tuple[float, float, float, float]) -> tuple[float, float]:
    """Torso roll and pitch (rad) of a quaternion (x, y, z, w): Bullet's Euler convention.

    The arithmetic of PyBullet's ``getEulerFromQuaternion``, the same bits
    without the engine, its pitch clamped to its constant for +-pi/2.
    """
    x, y, z, w = orn
    roll = math.atan2(2 * (y * z + w * x), w * w - x * x - y * y + z * z)
    sarg = -2 * (x * z - w * y)
    if sarg <= -1.0:
        pitch = -BULLET_HALF_PI
    elif sarg >= 1.0:
        pitch = BULLET_HALF_PI
    else:
        pitch = math.asin(sarg)
    return roll, pitch


#: The pitch PyBullet's getEulerFromQuaternion returns at +-90 degrees (its constant).
BULLET_HALF_PI = 0.5 * 3.141592538


class Simulation(ABC):
    """One physics world with the Nao: the interface every engine binding implements.

    Attributes every binding sets: ``time_step`` (s), ``substeps`` (physics
    steps per control cycle), ``ground_z`` (the start's ground height, m),
    ``n_floors`` (per-reset floors, 0 without), ``floor`` (the current one's
    index or None), ``joint_low``/``joint_high`` (rad, in
    :data:`nao_walk_env.joints.JOINT_NAMES` order), ``torque`` (N m per joint),
    ``nominal_mass`` (kg per body, base first), ``engine`` (its name).
    """

    engine: str
    #: What the joint motors take: ``"velocity"`` (:meth:`command`; SimSpark's
    #: motors) or ``"pd"`` (:meth:`command_pd`; the league server's motor command).
    motor: str = "velocity"

    # -- per reset --------------------------------------------------------------------

    @abstractmethod
    def set_friction(self, friction: float) -> None:
        """Effective foot-ground lateral friction coefficient."""

    @abstractmethod
    def set_torque_limit(self, torque: float) -> None:
        """Maximal motor torque of every joint (N m)."""

    @abstractmethod
    def set_mass_scale(self, scale: np.ndarray | None) -> None:
        """Scale each body's mass and inertia by ``scale[body]`` (None: nominal); then restore."""

    @abstractmethod
    def restore(self) -> None:
        """Back to the settled start state; a per-reset field back to floor 0."""

    @abstractmethod
    def set_floor(self, index: int) -> tuple[float, float]:
        """Shift the per-reset field to floor ``index`` (after :meth:`restore`); its offset (m)."""

    @abstractmethod
    def set_flat_floor(self) -> None:
        """Walk this reset on flat ground at the pad's height (after :meth:`restore`)."""

    @abstractmethod
    def set_joint_angles(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Set all 22 joint angles (rad) and rates (rad/s) at once."""

    # -- per cycle --------------------------------------------------------------------

    def joint_states(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (rad) and rates (rad/s) as arrays."""
        q, qd = self.joint_lists()
        return np.array(q), np.array(qd)

    @abstractmethod
    def joint_lists(self) -> tuple[list[float], list[float]]:
        """Joint angles (rad) and rates (rad/s) as lists of floats, JOINT_NAMES order."""

    @abstractmethod
    def contacts(self) -> tuple[float, float, bool]:
        """Normal force (N) on the left and right foot; whether any other body touches ground."""

    @abstractmethod
    def base(self) -> tuple[tuple, tuple, tuple, tuple]:
        """Torso position (m), quaternion (x, y, z, w), linear and angular velocity (world frame).

        A binding whose engine diverged (non-finite state, or an engine reset of it)
        returns a NaN position, so the trial's blow-up rule ends the trial.
        """

    @abstractmethod
    def command(self, velocity: np.ndarray | list[float]) -> None:
        """Send all joint angular velocity commands (rad/s)."""

    def command_pd(
        self,
        q_target: list[float],
        qd_target: list[float],
        kp: np.ndarray,
        kd: np.ndarray,
    ) -> None:
        """Send a PD command per joint, run by the motor at every physics step (``motor="pd"``).

        The torque ``kp (q_target - q) + kd (qd_target - dq/dt)``, clipped to the
        joint's torque range: the league server's ``(q, dq, kp, kd, 0)``.

        :param q_target: target angles (rad); :param qd_target: target rates (rad/s).
        :param kp: gains (N m/rad) per joint; :param kd: gains (N m s/rad) per joint.
        """
        raise NotImplementedError(
            f"engine {self.engine!r}: its motors take velocity commands (motor='velocity')"
        )

    @abstractmethod
    def push(self, force: tuple[float, float, float]) -> None:
        """Apply ``force`` (N, world frame) at the torso centre during the next physics step."""

    @abstractmethod
    def advance(self, substeps: int | None = None) -> None:
        """Run the physics substeps of one control cycle."""

    # -- views and the end --------------------------------------------------------------

    @abstractmethod
    def frame(self, width: int, height: int) -> np.ndarray:
        """One RGB frame ``(height, width, 3)`` uint8, a three-quarter view following the robot."""

    def sync_view(self) -> None:  # noqa: B027 (optional: only engines with a viewer to update)
        """Update an interactive viewer after a cycle (``render_mode="human"``)."""

    @abstractmethod
    def motor_torques(self) -> np.ndarray:
        """The torque (N m) each joint motor applied in the last physics step, JOINT_NAMES order."""

    @abstractmethod
    def self_contacts(self) -> list[tuple[str, str, float]]:
        """Contacts between two of the robot's own bodies now: ``(body, body, normal force N)``."""

    @abstractmethod
    def close(self) -> None:
        """Free the engine's resources (idempotent)."""
