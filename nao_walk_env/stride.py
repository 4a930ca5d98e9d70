"""The stride update rule, eq. (7) of the paper (from Matsumoto's thesis).

The CPG's entrainment cannot absorb a large change of state such as starting
to walk, so the stride grows at each touchdown up to ``alpha_max``::

    alpha_{t+1} = alpha_t + stride delta(t - t_touch)   if alpha_{t+1} < alpha_max
                  alpha_max                              otherwise          (7)

Reading (``docs/method.md`` section 3): ``alpha_0 = 0``; walking starts by stepping
in place and lengthens by ``stride`` at every touchdown of either foot. With
the rule switched off (the paper's ablation) the stride is ``alpha_max`` from
the first cycle.
"""

from __future__ import annotations


class StrideRule:
    """Stride ``alpha`` (m) as a function of the touchdowns so far, eq. (7).

    :param stride: increment per touchdown (m).
    :param alpha_max: maximal stride (m).
    :param enabled: apply the rule; if False the stride is always ``alpha_max``.
    :param alpha0: stride before the first touchdown (m), default 0.
    """

    def __init__(
        self, stride: float, alpha_max: float, enabled: bool = True, alpha0: float = 0.0
    ) -> None:
        if stride < 0.0 or alpha_max < 0.0:
            raise ValueError("stride and alpha_max must be >= 0")
        self.stride = float(stride)
        self.alpha_max = self._alpha_max0 = float(alpha_max)
        self.enabled = bool(enabled)
        self.alpha0 = min(float(alpha0), self.alpha_max)
        self.alpha = self.alpha0 if self.enabled else self.alpha_max

    def reset(self) -> None:
        """Back to the stride before the first touchdown (and no :meth:`cap`)."""
        self.alpha_max = self._alpha_max0
        self.alpha = self.alpha0 if self.enabled else self.alpha_max

    def touchdown(self, n: int = 1) -> float:
        """Apply ``n`` touchdown events; return the new stride (m)."""
        if self.enabled:
            for _ in range(n):
                nxt = self.alpha + self.stride
                self.alpha = nxt if nxt < self.alpha_max else self.alpha_max
        return self.alpha

    def cap(self, alpha_cap: float) -> None:
        """Cap the stride and its maximum at ``alpha_cap`` (m) from now on.

        Not in the paper: the stride reflex (:mod:`nao_walk_env.stride_reflex`).
        """
        if alpha_cap < self.alpha_max:
            self.alpha_max = alpha_cap
        if alpha_cap < self.alpha:
            self.alpha = alpha_cap
