"""The error of the run machinery: bad input or a folder that cannot be used.

:class:`RunError` means "the user's input or folder is wrong", not a crash:
the command line prints its message as one line and exits with code 2. It is
raised by every layer of :mod:`nao_walk_runs` (config checks, run folders,
comparisons, policy files) and by the drivers, so it lives here, apart from
the file helpers of :mod:`nao_walk_runs.atomic` (which still import it).
"""

from __future__ import annotations


class RunError(RuntimeError):
    """A run or comparison folder that cannot be created or resumed (bad input, not a crash)."""
