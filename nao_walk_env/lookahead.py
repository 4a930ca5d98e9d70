"""Targets extrapolated ahead of a late command (keyword ``target_lookahead``), beyond the paper.

An optional controller extension, off by default. Where a command acts one
cycle after the percept it answers (SimSpark; rcssservermj's parallel loop,
``T1Walk-v1``/``T1Walk-v2``), the PD chases the targets of the cycle before.
The generator's targets are smooth in time (the phase advances by ``omega dt``
a cycle, eq. 1), so the target of L cycles on is, to first order, the last
change carried on::

    q*_ahead = q* + L (q* - q*_prev)

``L`` in cycles (0: off, the paper's controller bit for bit; 1: one cycle, the
league's delay). A touch reset (eq. 2) jumps the phase: the first cycle after
it extrapolates the jump, which is why L stays an option, measured per env
(``docs/league.md``), and not a default of the paper's controller.
"""

from __future__ import annotations


def extrapolate(q_target: list[float], q_prev: list[float] | None, cycles: float) -> list[float]:
    """The targets ``cycles`` cycles ahead along their last change (rad).

    :param q_target: this cycle's targets (rad).
    :param q_prev: the last cycle's targets before extrapolation (rad), or None
        (the first cycle): then the targets unchanged.
    :param cycles: how far ahead (cycles, >= 0).
    """
    if q_prev is None or cycles == 0.0:
        return q_target
    return [t + cycles * (t - t0) for t, t0 in zip(q_target, q_prev, strict=True)]
