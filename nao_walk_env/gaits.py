"""Shipped gaits, as physical parameter values (see :mod:`nao_walk_env.params`)."""

from __future__ import annotations

from nao_walk_env.params import encode, from_dict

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
