"""``python -m nao_walk_runs.cli``: the ``nao-walk`` command."""

from . import main

if __name__ == "__main__":
    raise SystemExit(main())
