"""Shipped gaits, as physical parameter values (see :mod:`nao_walk_env.params`).

:data:`GAITS` maps a gait's name to its normalized 17-vector (the action of
``NaoWalk-v0``); ``NaoWalkResidual-v0``'s ``base_gait`` takes a name from it
or a vector (:func:`resolve_gait`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nao_walk_env.params import N_PARAMS, PARAM_NAMES, encode, from_dict

#: The shipped gaits, physical values. Each is the final recommendation (CMA-ES's
#: mean) of one ``nao-walk optimize`` run, whose config, report, held-out log
#: and trial log are in ``docs/results/<name>/``; ``docs/studies/gaits.md`` has the command
#: that reproduces each and its held-out card (``nao-walk card``).
#:
#: - ``default``: the all-round gait, trained on the ``robust`` preset (flat
#:   floor, joint noise, randomized friction, torque and masses, pushes): on
#:   held-out seeds 20/20 on flat floors (also with randomized physics and in
#:   30 s, drift under 1 m), 18/20 with pushes, 0.31 m/s;
#: - ``fast``: the fastest that never falls on flat ground, 0.52 m/s;
#: - ``rough``: the best on a 1 cm rough floor, a new floor per reset (short
#:   steps, 0.16 m/s); its search started from ``docs/results/rough/start.json``;
#: - ``rough-ext``: a rough-floor gait for the three controller extensions
#:   (beyond the paper; :data:`GAIT_ENV_KWARGS`): linear stance, heading and
#:   ankle feedback, searched from the rough search's midpoint.
GAIT_PARAMS: dict[str, dict[str, float]] = {
    # docs/results/default/: cma, 1600 episodes, K = 4
    "default": {
        "omega": 15.694274287050822,
        "K12": -1.7760494351387024,
        "K23": -9.108230471611023,
        "H": 0.23267504528164865,
        "h": 0.030960275325924158,
        "gamma": 0.15520873069763183,
        "p_gain1": 34.62101359665394,
        "d_gain1": 0.19245436415076256,
        "p_gain2": 26.007262088358402,
        "d_gain2": 0.3233640640974045,
        "p_gain3": 31.996663173660636,
        "d_gain3": 0.057460203766822815,
        "p_gain4": 26.164527751505375,
        "d_gain4": 0.09513531625270844,
        "roll": 0.1010578252375126,
        "stride": 0.012154099732637405,
        "alpha_max": 0.08092985749244691,
    },
    # docs/results/fast/: cma, 2400 episodes, K = 2
    "fast": {
        "omega": 15.196299032656936,
        "K12": -1.6558510065078735,
        "K23": -3.6983586847782135,
        "H": 0.23811943724751472,
        "h": 0.027478382214903833,
        "gamma": 0.2622812628746033,
        "p_gain1": 29.654770745895803,
        "d_gain1": 0.02788490056991577,
        "p_gain2": 23.33257432281971,
        "d_gain2": 0.18724499642848969,
        "p_gain3": 21.359396651387215,
        "d_gain3": 0.09281086921691895,
        "p_gain4": 14.843466490507126,
        "d_gain4": 0.21313105523586273,
        "roll": 0.10608255974948406,
        "stride": 0.017804795950651167,
        "alpha_max": 0.13702197074890138,
    },
    # docs/results/rough/: cma, 3200 episodes, K = 4
    "rough": {
        "omega": 15.219891477411243,
        "K12": -2.473447322845459,
        "K23": -9.98771458864212,
        "H": 0.21874682913068683,
        "h": 0.02843433175235987,
        "gamma": 0.22534866034984588,
        "p_gain1": 33.812948279082775,
        "d_gain1": 0.0034015625715255737,
        "p_gain2": 28.746280262246728,
        "d_gain2": 0.315772645175457,
        "p_gain3": 18.74470290541649,
        "d_gain3": 0.17871110141277313,
        "p_gain4": 19.494384840130806,
        "d_gain4": 0.03300680220127106,
        "roll": 0.050421643257141116,
        "stride": 0.01701877775788307,
        "alpha_max": 0.04319623112678528,
    },
    # docs/results/rough-ext/: cma, 960 episodes, K = 4
    "rough-ext": {
        "omega": 15.400467905750016,
        "K12": -2.1933001279830933,
        "K23": -9.99868392944336,
        "H": 0.22267992269247772,
        "h": 0.023816522508859635,
        "gamma": 0.2648438006639481,
        "p_gain1": 37.48107448220253,
        "d_gain1": 0.006277203559875488,
        "p_gain2": 35.39029659330845,
        "d_gain2": 0.21831519156694412,
        "p_gain3": 22.765006870031357,
        "d_gain3": 0.05016608536243439,
        "p_gain4": 49.12863650918007,
        "d_gain4": 0.0770099014043808,
        "roll": 0.06351315677165985,
        "stride": 0.016884740695357323,
        "alpha_max": 0.051745283603668216,
    },
}

#: The default gait's parameters (the ``default`` entry).
DEFAULT_GAIT: dict[str, float] = GAIT_PARAMS["default"]

#: The default gait as a normalized action, ready for ``env.step``.
DEFAULT_ACTION = encode(from_dict(DEFAULT_GAIT))

#: Named gaits, normalized (``[-1, 1]^17``, order :data:`PARAM_NAMES`).
GAITS: dict[str, np.ndarray] = {name: encode(from_dict(p)) for name, p in GAIT_PARAMS.items()}

#: The env kwargs a named gait needs beyond the paper's controller (a gait
#: found with a controller extension on); absent names need none.
GAIT_ENV_KWARGS: dict[str, dict[str, Any]] = {
    "rough-ext": {"stance_profile": "linear", "heading_gain": 0.5, "ankle_gain": 0.5},
}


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
