"""ARS's resume state for the per-cycle driver (:mod:`baselines.sb3_residual`).

At the start of every ARS update :func:`checkpointer` writes ``checkpoint.pt``
atomically: the policy's weight vector, the torch random state the update's
directions are drawn from, the step and update counts, the trials so far and
the run's elapsed time, as tensors and numbers (a torch file loaded with
``weights_only=True``; never a pickle). :func:`restore` puts a resumed run back
at the start of that update: the trials and held-out evaluations logged after
it are dropped and walked again, identically (ARS draws from torch's
generator only for its directions, and its episodes are deterministic).

A complete run keeps its last checkpoint (the start of the update its budget
cut short), so it can be extended to a larger budget: ARS's updates do not
depend on the budget (constant step size and noise), so the extended run is
the run that would have had the larger budget from the start.
"""

from __future__ import annotations

import time
from typing import Any

from baselines.checkpoint import trim_run, write_state
from baselines.common import SB3Run
from nao_walk_runs.errors import RunError

#: What ``checkpoint.pt`` holds: name -> type.
CHECKPOINT_KEYS = {
    "weights": "tensor",
    "rng": "tensor",
    "trials": int,
    "num_timesteps": int,
    "n_updates": int,
    "elapsed_s": float,
}


def checkpointer(run: SB3Run, rng: Any) -> Any:
    """The SB3 callback that writes ``checkpoint.pt`` at the start of each ARS update.

    ARS draws an update's directions before it evaluates them, so the state
    written at the start of update ``u`` holds the random state read at the
    start of update ``u - 1`` (after its draw; nothing else draws from torch's
    generator), or ``rng`` (the state before the first draw) for the first.
    """

    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoint(BaseCallback):
        def _on_training_start(self) -> None:
            self.rng = rng

        def _on_rollout_start(self) -> None:
            m = self.model
            write_state(run, m, {"weights": m.weights.detach().clone(), "rng": self.rng})
            self.rng = torch.get_rng_state()  # after this update's draw: the next one's start

        def _on_step(self) -> bool:
            return True

    return Checkpoint()


def restore(run: SB3Run, model: Any, ckpt: dict[str, Any] | None) -> None:
    """Put a resumed ARS run back at the start of its checkpoint's update.

    Drops from ``trials.jsonl`` and ``holdout.jsonl`` what came after the
    checkpoint (the unfinished update's episodes, walked again identically).
    """
    import torch

    folder = run.run_folder
    trim_run(run, 0 if ckpt is None else ckpt["trials"])
    if ckpt is None:  # killed before the first update: a fresh start
        return
    if ckpt["weights"].shape != model.weights.shape:
        raise RunError(f"{folder.dir}: the checkpoint's policy does not fit this run's")
    run.t0 = time.time() - ckpt["elapsed_s"]
    model.weights = ckpt["weights"].clone()
    model.policy.load_from_vector(model.weights.cpu())
    model.num_timesteps = ckpt["num_timesteps"]
    model._n_updates = ckpt["n_updates"]
    torch.set_rng_state(ckpt["rng"])
