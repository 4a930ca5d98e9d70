"""Shipped gaits, as physical parameter values (see :mod:`nao_walk_env.params`).

:data:`GAITS` maps a gait's name to its normalized 17-vector (the action of
``NaoWalk-v0``); ``NaoWalkResidual-v0``'s ``base_gait`` takes a name from it
or a vector (:func:`resolve_gait`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nao_walk_env.params import N_PARAMS, PARAM_NAMES, encode, from_dict

#: The default gait: 4.3 m in the 10 s trial (0.43 m/s) on flat ground, no fall
#: over 10 reset seeds, with touch feedback and the stride update on. Found by
#: ``scripts/search_default_gait.py`` (pycma) in four stages; see BENCHMARKS.md,
#: "The default gait".
DEFAULT_GAIT: dict[str, float] = {
    "omega": 15.1506,
    "K12": -1.8738,
    "K23": -6.8976,
    "H": 0.2255,
    "h": 0.0293,
    "gamma": 0.1782,
    "p_gain1": 34.6246,
    "d_gain1": 0.0167,
    "p_gain2": 28.1348,
    "d_gain2": 0.1234,
    "p_gain3": 28.5669,
    "d_gain3": 0.0452,
    "p_gain4": 28.2617,
    "d_gain4": 0.1573,
    "roll": 0.1158,
    "stride": 0.0165,
    "alpha_max": 0.1087,
}

#: The default gait as a normalized action, ready for ``env.step``.
DEFAULT_ACTION = encode(from_dict(DEFAULT_GAIT))

#: Named base gaits, normalized (``[-1, 1]^17``, order :data:`PARAM_NAMES`).
GAITS: dict[str, np.ndarray] = {"default": DEFAULT_ACTION}

#: The env kwargs a named gait needs beyond the paper's controller (a gait
#: found with a controller extension on); absent names need none.
GAIT_ENV_KWARGS: dict[str, dict[str, Any]] = {}


def resolve_gait(gait: Any) -> np.ndarray:
    """A gait name of :data:`GAITS` or a normalized 17-vector, as a float64 copy.

    :raises ValueError: unknown name, wrong shape, non-finite or outside ``[-1, 1]``.
    """
    if isinstance(gait, str):
        if gait not in GAITS:
            raise ValueError(f"unknown gait {gait!r}: expected one of {sorted(GAITS)} or a vector")
        return np.array(GAITS[gait], dtype=np.float64)
    try:
        v = np.array(gait, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(
            f"gait must be a name of GAITS or a normalized {N_PARAMS}-vector, got {gait!r}"
        ) from e
    if v.shape != (N_PARAMS,):
        raise ValueError(f"a gait vector must have shape ({N_PARAMS},), got {v.shape}")
    bad = [PARAM_NAMES[i] for i in np.flatnonzero(~np.isfinite(v) | (np.abs(v) > 1.0))]
    if bad:
        raise ValueError(f"a gait vector must be finite and normalized to [-1, 1]; bad: {bad}")
    return v
