"""The run machinery of nao-walk: the walking task, evaluation backends, run folders,
held-out evaluation, run summaries, comparisons and their reports, the drivers' registry,
trained policies' deployment and the ``nao-walk`` CLI.

Layering: this package uses both :mod:`nao_walk_env` (the env) and
:mod:`optimizers` (the env-agnostic optimizer core); neither imports it. The
drivers (:mod:`baselines`) use it and register themselves
(:mod:`nao_walk_runs.drivers`); it never imports them.
"""

import warnings

# The run machinery runs NaoWalk-v0 on purpose (task.ENV_ID): gymnasium's nag that
# a v1 exists would print on every run and in every worker. Gymnasium's logger
# installs a "once" filter for its own warnings at import, so it is imported first
# and this narrower filter goes in front of it.
import gymnasium  # noqa: E402, F401

warnings.filterwarnings(
    "ignore",
    message=r".*The environment NaoWalk(Residual)?-v0 is out of date",
    category=DeprecationWarning,
)
