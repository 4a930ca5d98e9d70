"""What the ARS and PPO resume states share (:mod:`baselines.ars_checkpoint`,
:mod:`baselines.ppo_checkpoint`): the file, its checked reading, and the trimming
of a resumed run's records back to its checkpoint.

A checkpoint is a torch file of tensors, state dicts and numbers, read with
``weights_only=True``: never a pickle a user could be handed.
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from baselines.common import SB3Run
from nao_walk_runs.atomic import atomic_write_bytes
from nao_walk_runs.errors import RunError
from nao_walk_runs.runfolder import HOLDOUT, TRIALS

#: The resume state in a run folder (kept when the run completes: it can be extended).
CHECKPOINT_PT = "checkpoint.pt"


def _is(value: Any, kind: Any) -> bool:
    import torch

    if kind == "tensor":
        return isinstance(value, torch.Tensor)
    if kind == "state":  # a state dict
        return isinstance(value, dict)
    return type(value) is kind


def read_state(folder: Path, keys: Mapping[str, Any], algo: str) -> dict[str, Any] | None:
    """The checkpoint in ``folder``, checked to hold exactly ``keys`` (None if there is none).

    :param folder: the run folder.
    :param keys: entry name -> ``"tensor"``, ``"state"`` (a state dict) or a Python type.
    :param algo: the algorithm the run folder's config names; a checkpoint that names
        another one (its ``algo`` entry, if it has one) is refused.
    :raises RunError: a corrupt or foreign ``checkpoint.pt``.
    """
    import torch

    path = Path(folder) / CHECKPOINT_PT
    if not path.exists():
        return None
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
        if not isinstance(state, dict) or set(state) != set(keys):
            raise ValueError(f"expected the entries {', '.join(keys)}")
        for key, kind in keys.items():
            if not _is(state[key], kind):
                raise ValueError(f"{key} is not a {getattr(kind, '__name__', kind)}")
        if state.get("algo", algo) != algo:
            raise ValueError(f"a checkpoint of {state['algo']!r}, not of {algo!r}")
    except (OSError, ValueError, RuntimeError, EOFError, pickle.UnpicklingError) as exc:
        msg = " ".join(str(exc).split())
        raise RunError(
            f"{path}: not a checkpoint of this driver: {type(exc).__name__}: {msg}"
        ) from exc
    return state


def write_state(run: SB3Run, model: Any, state: Mapping[str, Any]) -> None:
    """Write ``checkpoint.pt`` atomically: ``state`` and the counts every checkpoint holds.

    :param run: the run (its trials, start time and folder).
    :param model: the SB3 model (its step and update counts).
    :param state: the algorithm's own entries.
    """
    import io
    import time

    import torch

    full = {
        **state,
        "trials": run.trials,
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "elapsed_s": float(time.time() - run.t0),
    }
    buf = io.BytesIO()
    torch.save(full, buf)
    atomic_write_bytes(run.run_folder.dir / CHECKPOINT_PT, buf.getvalue())


def trim_run(run: SB3Run, n: int) -> None:
    """Keep a resumed run's first ``n`` trials and the held-out evaluations up to them.

    What came after a checkpoint is walked again, identically; a "final"
    evaluation closes a run, so the resumed one (maybe on a larger budget) makes its own.

    :raises RunError: ``trials.jsonl`` holds fewer than ``n`` trials.
    """
    folder = run.run_folder
    records, _ = folder.load_trials()
    if len(records) < n:
        raise RunError(
            f"{folder.dir}: the checkpoint counts {n} trials, trials.jsonl holds {len(records)}"
        )
    keep = records[:n]
    hold = [h for h in folder.load_holdout() if int(h["at_trials"]) <= n and h["due"] != "final"]
    folder.rewrite(TRIALS, keep)
    folder.rewrite(HOLDOUT, hold)
    run.restore(keep, hold)
