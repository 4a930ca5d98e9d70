"""Shipped gaits, as physical parameter values (see :mod:`nao_walk_env.params`)."""

from __future__ import annotations

from nao_walk_env.params import encode, from_dict

#: The default gait. How it was found: see BENCHMARKS.md ("The default gait").
DEFAULT_GAIT: dict[str, float] = {
    "omega": 9.42,
    "K12": -2.0,
    "K23": -2.0,
    "H": 0.23,
    "h": 0.03,
    "gamma": 0.05,
    "p_gain1": 30.0,
    "d_gain1": 0.05,
    "p_gain2": 30.0,
    "d_gain2": 0.05,
    "p_gain3": 30.0,
    "d_gain3": 0.05,
    "p_gain4": 30.0,
    "d_gain4": 0.05,
    "roll": 0.10,
    "stride": 0.01,
    "alpha_max": 0.06,
}

#: The default gait as a normalized action, ready for ``env.step``.
DEFAULT_ACTION = encode(from_dict(DEFAULT_GAIT))
