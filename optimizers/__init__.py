"""Env-agnostic ask/tell optimizers (numpy, and pycma for ``cma``).

``paper-es`` (the paper's (40+40)-ES with eq. (8)), ``cma`` (pycma) and
``random`` are built in; plugins register through the ``nao_walk_env.optimizers``
entry-point group. Every optimizer minimizes: ``tell`` takes losses, as
:func:`minimize`, pycma, nevergrad and evosax do (:mod:`optimizers.base`).
Importing this package imports neither gymnasium, pybullet nor
:mod:`nao_walk_env`.
"""

from .api import MinimizeResult, make, minimize
from .base import (
    INVALID_LOSS,
    BaseOptions,
    Best,
    Optimizer,
    OptionsError,
    ReplayMismatch,
    TrialResult,
    check_candidates,
    describe_options,
    option,
    options_from_dict,
    read_record,
    replay,
)
from .registry import GROUP, Registry, RegistryError, default_registry

__all__ = [
    "GROUP",
    "INVALID_LOSS",
    "BaseOptions",
    "Best",
    "MinimizeResult",
    "Optimizer",
    "OptionsError",
    "Registry",
    "RegistryError",
    "ReplayMismatch",
    "TrialResult",
    "check_candidates",
    "default_registry",
    "describe_options",
    "make",
    "minimize",
    "option",
    "options_from_dict",
    "read_record",
    "replay",
]
