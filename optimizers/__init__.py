"""Optimizer plugins (ask/tell), evaluation backends, run folders and the ``nao-walk`` CLI.

Layering: this package imports :mod:`nao_walk_env`; the env never imports it.
"""

from .base import Optimizer, OptionsError, ReplayMismatch, TrialResult, option, replay
from .registry import GROUP, Registry, RegistryError, default_registry

__all__ = [
    "GROUP",
    "Optimizer",
    "OptionsError",
    "Registry",
    "RegistryError",
    "ReplayMismatch",
    "TrialResult",
    "default_registry",
    "option",
    "replay",
]
