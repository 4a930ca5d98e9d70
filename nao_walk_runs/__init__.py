"""The run machinery of nao-walk: the walking task, evaluation backends, run folders,
held-out evaluation, comparisons, reports and the ``nao-walk`` CLI.

Layering: this package uses both :mod:`nao_walk_env` (the env) and
:mod:`optimizers` (the env-agnostic optimizer core); neither imports it.
"""
