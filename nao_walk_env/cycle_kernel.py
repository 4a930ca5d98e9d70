"""The compiled per-cycle arithmetic, if built: :data:`KERNEL` (``nao_walk_env/_cycle.c``).

It does what the Python of the controller's targets and PD, eq. (1)'s Euler
step, the trial's bookkeeping after the physics (:func:`nao_walk_env.trial.after_physics`),
the loops over the sensor reads (``PyBulletSim.joint_lists``, ``PyBulletSim.contacts``),
the residual env's action check and its observation do, with the same IEEE
operations in the same order, so the same bits (``tests/test_cycle_kernel.py``);
only faster (BENCHMARKS.md, "Residual env against raw physics"). ``setup.py``
builds it when a C compiler is at hand; otherwise, or with the environment
variable ``NAO_WALK_PURE_PYTHON`` set, :data:`KERNEL` is None and the Python runs.
Read at construction: a controller, sim, trial or env built after ``KERNEL``
is set to None runs the Python.
"""

from __future__ import annotations

import os
from array import array
from collections.abc import Iterable
from types import ModuleType

from nao_walk_env.ik import NAO_LEG
from nao_walk_env.robots import Robot

KERNEL: ModuleType | None
try:
    if os.environ.get("NAO_WALK_PURE_PYTHON"):
        raise ImportError("NAO_WALK_PURE_PYTHON is set")
    from nao_walk_env import _cycle as KERNEL  # noqa: N812
except ImportError:  # not built (no C compiler at install), or switched off
    KERNEL = None


def fits(robot: Robot) -> bool:
    """Whether :data:`KERNEL` was compiled for ``robot``'s layout and leg.

    The kernel's targets and PD are those of 10 held joints, two canonical legs
    and the leg lengths of :mod:`nao_walk_env.ik` at import; another robot runs
    the Python (the same arithmetic).
    """
    return (
        KERNEL is not None
        and robot.n_held == 10
        and robot.canonical_legs
        and robot.leg == NAO_LEG
    )


def packed(values: Iterable[float]) -> bytes:
    """Constants as the kernel takes them unboxed: native doubles (the same bits as the floats)."""
    return array("d", values).tobytes()
