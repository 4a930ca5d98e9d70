"""Shipped gaits, as physical parameter values (see :mod:`nao_walk_env.params`).

:data:`GAITS` maps a gait's name to its normalized 17-vector (the action of
``NaoWalk-v1``). The plain names (``default``, ``fast``, ``rough``,
``rough-ext``) are the gaits searched on ``NaoWalk-v1``; the same names with
``-v0`` are the gaits shipped before them, searched on ``NaoWalk-v0``. On a
``-v0`` env a plain name means its ``-v0`` gait (:func:`gait_name`), so that
everything recorded on ``NaoWalk-v0`` walks bit for bit as it did.
``NaoWalkResidual``'s ``base_gait`` takes a name or a vector
(:func:`resolve_gait`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nao_walk_env.params import N_PARAMS, PARAM_NAMES, encode, from_dict

#: The names of the shipped gaits (each also with ``-v0``).
GAIT_NAMES = ("default", "fast", "rough", "rough-ext")

#: The gaits shipped before, searched on ``NaoWalk-v0`` (self-collision on),
#: each the final recommendation (CMA-ES's mean) of one ``nao-walk optimize``
#: run kept in ``docs/results/<name>/`` (``default``, ``fast``, ``rough``,
#: ``rough-ext``); the 0.1 studies and ``NaoWalk-v0`` use them.
GAIT_PARAMS_V0: dict[str, dict[str, float]] = {
    # docs/results/default/: cma, 1600 episodes, K = 4
    "default-v0": {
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
    "fast-v0": {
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
    "rough-v0": {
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
    "rough-ext-v0": {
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

#: The shipped gaits of ``NaoWalk-v1``, physical values: for each, five CMA-ES
#: runs from the ``-v0`` gait on PyBullet; of their answers and that start, the
#: one chosen on the validation set is shipped; runs, spread and claim-set cards in
#: ``docs/results/gaits-v1/`` (``experiments/gait_search.py``), targets and
#: figures in ``docs/studies/gaits.md``.
#:
#: - ``default``: the all-round gait, searched on the ``robust`` preset (joint
#:   noise, randomized friction, torque and masses, pushes) with drift weight 3;
#: - ``fast``: the fastest that does not fall on flat ground;
#: - ``rough``: for 1 cm rough floors, a new floor per reset (short steps);
#: - ``rough-ext``: a rough-floor gait for the three controller extensions
#:   (beyond the paper; :data:`GAIT_ENV_KWARGS`): linear stance, heading and
#:   ankle feedback.
GAIT_PARAMS: dict[str, dict[str, float]] = {
    # docs/results/gaits-v1/default/seed3/: chosen on the validation set
    "default": {
        "omega": 13.459889373615244,
        "K12": -2.3348604141155676,
        "K23": -9.99999268312691,
        "H": 0.2484158599230786,
        "h": 0.020182285787190977,
        "gamma": 0.20374778218228998,
        "p_gain1": 30.89058535735579,
        "d_gain1": 0.15101906044767277,
        "p_gain2": 29.429816801417655,
        "d_gain2": 0.3518838658748713,
        "p_gain3": 34.08744802856995,
        "d_gain3": 0.07299178013659682,
        "p_gain4": 27.642437195149554,
        "d_gain4": 0.0812950643850733,
        "roll": 0.09707959243524861,
        "stride": 0.016906690955732266,
        "alpha_max": 0.10666683345020062,
    },
    # docs/results/gaits-v1/fast/seed2/: chosen on the validation set
    "fast": {
        "omega": 14.652536974262446,
        "K12": -2.3927234052380513,
        "K23": -6.67606906287936,
        "H": 0.25198448919835476,
        "h": 0.029870231189670814,
        "gamma": 0.29351108366645984,
        "p_gain1": 25.26565018326111,
        "d_gain1": 0.0944747327371018,
        "p_gain2": 16.719255836227983,
        "d_gain2": 0.17866211881996988,
        "p_gain3": 12.827480121365515,
        "d_gain3": 0.21449520905788066,
        "p_gain4": 17.37899824164502,
        "d_gain4": 0.21954352536553923,
        "roll": 0.12248735253604968,
        "stride": 0.022001500629315385,
        "alpha_max": 0.1447448897507587,
    },
    # rough-v0, kept: chosen on the validation set over docs/results/gaits-v1/rough/
    "rough": dict(GAIT_PARAMS_V0["rough-v0"]),
    # docs/results/gaits-v1/rough-ext/seed4/: chosen on the validation set
    "rough-ext": {
        "omega": 14.984506944522307,
        "K12": -1.5107918783249001,
        "K23": -9.197447675602923,
        "H": 0.20224303436113478,
        "h": 0.02919708884857456,
        "gamma": 0.2275865467793898,
        "p_gain1": 36.74078046895155,
        "d_gain1": 0.030436344080610828,
        "p_gain2": 37.636710883817095,
        "d_gain2": 0.23395968875738926,
        "p_gain3": 27.419120522907644,
        "d_gain3": 0.031174075115700167,
        "p_gain4": 47.01707763454262,
        "d_gain4": 0.05014262934493843,
        "roll": 0.04728057191500478,
        "stride": 0.017222732509678953,
        "alpha_max": 0.042078505427140006,
    },
}

GAIT_PARAMS.update(GAIT_PARAMS_V0)

#: The default gait's parameters (the ``default`` entry).
DEFAULT_GAIT: dict[str, float] = GAIT_PARAMS["default"]

#: The default gait as a normalized action, ready for ``env.step``.
DEFAULT_ACTION = encode(from_dict(DEFAULT_GAIT))

#: Named gaits, normalized (``[-1, 1]^17``, order :data:`PARAM_NAMES`).
GAITS: dict[str, np.ndarray] = {name: encode(from_dict(p)) for name, p in GAIT_PARAMS.items()}

#: The env kwargs a named gait needs beyond the paper's controller (a gait
#: found with a controller extension on); absent names need none.
GAIT_ENV_KWARGS: dict[str, dict[str, Any]] = {
    name: {"stance_profile": "linear", "heading_gain": 0.5, "ankle_gain": 0.5}
    for name in ("rough-ext", "rough-ext-v0")
}


def env_version(env_id: str | None) -> int:
    """The version of an env id (``"NaoWalk-v0"`` -> 0, ``"nao_walk_env:NaoWalkResidual-v1"``
    -> 1); None means the current one, 1.

    :raises ValueError: an id without a ``-vN`` suffix.
    """
    if env_id is None:
        return 1
    tail = str(env_id).rsplit("-v", 1)
    if len(tail) != 2 or not tail[1].isdigit():
        raise ValueError(f"env id {env_id!r} has no version suffix -vN")
    return int(tail[1])


def gait_name(name: str, version: int = 1) -> str:
    """The :data:`GAITS` entry a gait name means on an env version.

    On a ``-v0`` env a plain name (``default``) means its ``-v0`` gait, searched on
    that env, so that runs and policies recorded on ``-v0`` replay bit for bit.

    :param name: a gait name.
    :param version: the env's version (:func:`env_version`).
    """
    if version == 0 and f"{name}-v0" in GAITS:
        return f"{name}-v0"
    return name


def resolve_gait(gait: Any, version: int = 1) -> np.ndarray:
    """A gait name of :data:`GAITS` or a normalized 17-vector, as a float64 copy.

    :param gait: the name (as :func:`gait_name` reads it on ``version``) or the vector.
    :param version: the env's version.
    :raises ValueError: unknown name, wrong shape, non-finite or outside ``[-1, 1]``.
    """
    if isinstance(gait, str):
        if gait not in GAITS:
            raise ValueError(f"unknown gait {gait!r}: expected one of {sorted(GAITS)} or a vector")
        return np.array(GAITS[gait_name(gait, version)], dtype=np.float64)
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
