"""What the two SB3 drivers share, so that each piece exists once.

:mod:`baselines.sb3_baseline` (one env step = one trial on ``NaoWalk-v0``) and
:mod:`baselines.sb3_residual` (one episode = one trial on ``NaoWalkResidual-v0``)
differ in the env wrapper that turns the algorithm's steps into trials, in how
a held-out episode is walked and in what a saved policy holds. The rest is here:

- the algorithm classes (:func:`model_class`) and the check of option names
  (:func:`check_options`);
- the validation and ``config.json`` of a run (:func:`build_sb3_config`);
- the state of a run (:class:`SB3Run`): its trials, the held-out evaluations
  (when due, the final one reusing the last when nothing was learned since,
  the ``holdout.jsonl`` record, ``policy.pt``) and the end of the run
  (``best.json``, the summary, ``status.json``);
- the torch state dict of a policy (:func:`save_weights`, never a pickle);
- the command line (:func:`parse_cli`, :func:`cli_inputs`, :func:`holdout_args`,
  :func:`cli_main`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

from nao_walk_runs.atomic import share_mode
from nao_walk_runs.checks import check_holdout
from nao_walk_runs.errors import RunError
from nao_walk_runs.evaluation import holdout_seeds
from nao_walk_runs.runfolder import PARTIAL, RunFolder, build_config, holdout_due
from nao_walk_runs.task import WalkTask, is_count

#: The policy weights of a run folder (a torch state dict).
POLICY = "policy.pt"
#: Package versions recorded in ``config.json`` beside the project's own.
EXTRA_VERSIONS = ("stable-baselines3", "sb3-contrib", "torch")

#: A held-out walk: ``(env, reset seeds) -> (normalized, physical, report)``, where
#: ``normalized`` / ``physical`` are the candidate the record names and ``report``
#: is :func:`nao_walk_runs.evaluation.evaluation_record`'s.
Walk = Callable[[Any, list[int]], tuple[Sequence[float], Mapping[str, float], dict[str, Any]]]


class BudgetSpent(Exception):
    """Raised by a driver's env wrapper when the algorithm asks for more than the budget."""


def model_class(algo: str, names: Collection[str], purpose: str) -> Any:
    """The SB3 (or sb3-contrib, for ``ars``) class of an algorithm.

    :param algo: the algorithm name.
    :param names: the names the driver knows (``ppo``, ``sac``, ``td3``, ``ars``).
    :param purpose: who needs SB3, for the ImportError message.
    :raises ImportError: SB3 (or sb3-contrib for ARS) is missing.
    :raises KeyError: ``algo`` is not one of ``names``.
    """
    try:
        import stable_baselines3 as sb3
    except ImportError as exc:  # optional part
        raise ImportError(f"{purpose} need: pip install 'nao-walk[sb3]'") from exc
    if algo == "ars":
        try:
            from sb3_contrib import ARS
        except ImportError as exc:
            raise ImportError("ARS needs sb3-contrib: pip install 'nao-walk[sb3]'") from exc
        return ARS
    classes = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}
    return {n: c for n, c in classes.items() if n in names}[algo]


def check_options(model_cls: Any, options: Mapping[str, Any]) -> None:
    """Refuse option names the algorithm's constructor does not take (before any file exists).

    :param model_cls: the algorithm class (see :func:`model_class`).
    :param options: the option names and values.
    :raises ValueError: an unknown name.
    """
    import inspect

    # the drivers set seed, device and verbose themselves (as options: a TypeError later)
    fixed = {"self", "env", "seed", "device", "verbose", "_init_setup_model"}
    known = set(inspect.signature(model_cls.__init__).parameters) - fixed
    bad = sorted(set(options) - known)
    if bad:
        raise ValueError(
            f"unknown option(s) {', '.join(bad)} for {model_cls.__name__}; "
            f"known: {', '.join(sorted(known))}"
        )


def build_sb3_config(
    algos: Mapping[str, Mapping[str, Any]],
    algo: str,
    budget: int,
    seed: int,
    env_kwargs: Mapping[str, Any] | None,
    algo_kwargs: Mapping[str, Any] | None,
    *,
    model_cls: Callable[[str], Any],
    env_id: str,
    seeds_per_candidate: int,
    holdout: int,
    holdout_every: int | None,
    holdout_seed: int,
    budget_rule: str | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """Validate the options, held-out settings and budget of a known algorithm; return the config.

    Nothing is written. The algorithm name is checked by the caller (its message
    names the env).

    :param algos: the driver's default settings per algorithm.
    :param algo: a key of ``algos``.
    :param budget: training episodes, at least ``seeds_per_candidate``.
    :param seed: run seed.
    :param env_kwargs: env keyword arguments.
    :param algo_kwargs: overrides of ``algos[algo]``.
    :param model_cls: the driver's algorithm classes (``algo -> class``).
    :param env_id: the env id.
    :param seeds_per_candidate: K.
    :param holdout: held-out episodes per evaluation.
    :param holdout_every: evaluation period in episodes (None: at the end only).
    :param holdout_seed: held-out seed.
    :param budget_rule: what the budget must be, for the error message
        (default ``an integer >= K``).
    :param extra: more ``config.json`` entries (after ``algo``).
    :raises ValueError: options not a mapping, unknown option names, bad budget.
    :raises RunError: bad held-out settings or K.
    :raises ImportError: SB3 is missing.
    """
    if algo_kwargs is not None and not isinstance(algo_kwargs, Mapping):
        raise ValueError("algorithm options must be a JSON object")
    check_options(model_cls(algo), algo_kwargs or {})
    check_holdout(holdout, holdout_every)
    task = WalkTask(dict(env_kwargs or {}), env_id, seeds_per_candidate)
    if not is_count(budget, seeds_per_candidate):
        rule = budget_rule or f"an integer >= {seeds_per_candidate}"
        raise ValueError(f"budget must be {rule}, got {budget!r}")
    return build_config(
        f"sb3-{algo}",
        {**algos[algo], **dict(algo_kwargs or {})},
        budget,
        seed,
        task.config(),
        holdout=holdout,
        holdout_every=holdout_every,
        holdout_seed=holdout_seed,
        extra_versions=EXTRA_VERSIONS,
        algo=algo,
        **extra,
    )


def save_weights(model: Any, path: Path) -> None:
    """Write the policy's torch state dict to ``path`` atomically (group-shared mode).

    :param model: an SB3 model.
    :param path: the ``policy.pt`` to (re)write.
    """
    import torch

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        torch.save(model.policy.state_dict(), tmp)
        share_mode(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


class SB3Run:
    """One SB3 run: its trials, held-out evaluations, progress bar and end.

    The driver's env wrapper logs each trial with :meth:`log_trial`; the driver
    calls :meth:`evaluate` when a held-out evaluation may be due, then
    :meth:`train`, :meth:`close` and :meth:`finish`.

    :param cfg: the run config.
    :param episodes_per_trial: K (1 on the per-cycle env).
    :param make_eval_env: builds the held-out env (once, at the first evaluation).
    :param walk: walks the current deterministic policy on held-out seeds (see :data:`Walk`).
    :param save_policy: saves the current policy into the run folder.
    :param progress: show a progress bar (episodes) on stderr.
    :param folder: the run folder, or None until the driver sets :attr:`folder`.
    """

    def __init__(
        self,
        cfg: Mapping[str, Any],
        *,
        episodes_per_trial: int,
        make_eval_env: Callable[[], Any],
        walk: Walk,
        save_policy: Callable[[], None],
        progress: bool,
        folder: RunFolder | None = None,
    ) -> None:
        self.cfg = cfg
        self.k = episodes_per_trial
        self.folder = folder
        self.t0 = time.time()
        self.records: list[dict[str, Any]] = []
        self.holdout: list[dict[str, Any]] = []
        self.best_trial: dict[str, Any] | None = None
        self.eval_env: Any = None
        self._make_eval_env = make_eval_env
        self._walk = walk
        self._save_policy = save_policy
        self.pbar: Any = None
        if progress:
            from tqdm import tqdm

            self.pbar = tqdm(
                total=int(cfg["budget"]), unit="episode", file=sys.stderr, dynamic_ncols=True
            )

    @property
    def run_folder(self) -> RunFolder:
        """The run folder (set before training)."""
        if self.folder is None:
            raise RuntimeError("the run folder is not created yet")
        return self.folder

    @property
    def trials(self) -> int:
        """Trials logged so far."""
        return len(self.records)

    @property
    def episodes(self) -> int:
        """Training episodes so far (trials times K)."""
        return len(self.records) * self.k

    def log_trial(self, rec: dict[str, Any]) -> None:
        """Append a finished trial to ``trials.jsonl``, keep it and the best one so far.

        :param rec: a :func:`nao_walk_runs.runfolder.trial_record`.
        """
        self.run_folder.log_trial(rec)
        self.records.append(rec)
        self._keep_best(rec)
        if self.pbar is not None:
            self.pbar.update(self.k)

    def evaluate(self, final: bool) -> None:
        """Run the held-out evaluation(s) now due, log one record and save the policy.

        The final evaluation right after another one (no trial since: the same
        policy) reuses its figures instead of walking again.

        :param final: the end of the run (an evaluation is due in any case).
        """
        cfg, holdout = self.cfg, self.holdout
        done = {h["due"] for h in holdout}
        due = [d for d in holdout_due(cfg, self.episodes) if d not in done]
        if final and "final" not in done:
            due.append("final")
        n = int(cfg["holdout"])
        if not due or n <= 0:
            return
        if due == ["final"] and holdout and holdout[-1]["at_trials"] == self.trials:
            # nothing was learned since the last evaluation: the same policy, the same figures
            rec = {**holdout[-1], "due": "final", "covers": ["final"], "final": True}
            self.run_folder.log_holdout(rec)
            holdout.append(rec)
            return
        if self.eval_env is None:
            self.eval_env = self._make_eval_env()
        seeds = holdout_seeds(int(cfg["holdout_seed"]), n)
        x, physical, res = self._walk(self.eval_env, seeds)
        rec = {
            "due": due[-1],
            "covers": due,
            "final": due[-1] == "final",
            "at_episodes": self.episodes,
            "at_trials": self.trials,
            "generation": self.trials,
            "normalized": [float(v) for v in x],
            "physical": physical,
            "holdout_seed": int(cfg["holdout_seed"]),
            "policy": POLICY,
            **res,
        }
        self.run_folder.log_holdout(rec)
        holdout.append(rec)
        self._save_policy()
        if self.pbar is not None:
            self.pbar.set_postfix_str(
                f"held-out {rec['episodes'] - rec['falls']}/{rec['episodes']} no fall, "
                f"{rec['distance_mean_m']:.2f} m"
            )

    def _keep_best(self, rec: dict[str, Any]) -> None:
        """Keep ``rec`` as the best trial if it beats it (the first of equals stays)."""
        if self.best_trial is None or rec["fitness"] > self.best_trial["fitness"]:
            self.best_trial = rec

    def restore(self, records: list[dict[str, Any]], holdout: list[dict[str, Any]]) -> None:
        """Take back the trials and held-out evaluations of a resumed run (already on disk).

        :param records: the trial records kept, in order.
        :param holdout: the held-out records kept, in order.
        """
        self.records, self.holdout = list(records), list(holdout)
        self.best_trial = None
        for rec in self.records:
            self._keep_best(rec)
        if self.pbar is not None:
            self.pbar.update(self.episodes)

    def train(
        self, model: Any, total_timesteps: int, callback: Any = None, resumed: bool = False
    ) -> None:
        """``model.learn`` until the budget is spent, then the final held-out evaluation.

        :param model: the SB3 model (its env wrapper raises :class:`BudgetSpent`, or
            ``callback`` stops it, at the budget).
        :param total_timesteps: an upper bound on the steps of the budget (counted from
            the model's ``num_timesteps`` when ``resumed``).
        :param callback: an SB3 callback, or None.
        :param resumed: the model continues a run (its step count is kept).
        """
        from stable_baselines3.common.logger import Logger

        # SB3's default logger makes a folder under the temp dir at every learn(), even at
        # verbose=0; the run folder already records everything, so log nowhere
        model.set_logger(Logger(folder=None, output_formats=[]))
        try:
            model.learn(
                total_timesteps=total_timesteps, callback=callback, reset_num_timesteps=not resumed
            )
        except BudgetSpent:
            pass  # the unfinished iteration is dropped: the policy of the last update stays
        self.evaluate(final=True)

    def close(self, *envs: Any) -> None:
        """Close the training env(s), the held-out env and the progress bar."""
        for env in envs:
            env.close()
        if self.eval_env is not None:
            self.eval_env.close()
        if self.pbar is not None:
            self.pbar.close()

    def last_holdout(self) -> dict[str, Any] | None:
        """The last held-out record without the candidate (``best.json``'s ``holdout``)."""
        if not self.holdout:
            return None
        return {k: v for k, v in self.holdout[-1].items() if k not in ("normalized", "physical")}

    def finish(self, best: dict[str, Any], extra: Mapping[str, Any], wall: float) -> dict[str, Any]:
        """Write ``best.json``, the summary and ``status.json``; drop the journal; unlock.

        :param best: the ``best.json`` content.
        :param extra: more lines of the summary.
        :param wall: the run's wall time (s).
        :return: ``best``.
        """
        folder = self.run_folder
        folder.write_best(best)
        folder.write_summary(self.cfg, self.records, self.holdout, best, dict(extra))
        (folder.dir / PARTIAL).unlink(missing_ok=True)
        folder.write_status(
            {
                "complete": True,
                "trials": self.trials,
                "episodes": self.episodes,
                "budget": int(self.cfg["budget"]),
                "holdout_evaluations": len(self.holdout),
                "wall_time_s": round(wall, 3),
            }
        )
        folder.close()
        return best


def parse_cli(
    argv: list[str] | None,
    description: str,
    algos: Collection[str],
    algo: str,
    budget: int,
    *,
    seeds_per_candidate: bool,
    resume: bool = False,
) -> argparse.Namespace:
    """Parse the command line of a driver.

    :param argv: the arguments (None: ``sys.argv[1:]``).
    :param description: what the driver does.
    :param algos: the algorithm names.
    :param algo: the default algorithm.
    :param budget: the default budget (episodes).
    :param seeds_per_candidate: offer ``--seeds-per-candidate``.
    :param resume: offer ``--resume DIR`` (then ``--out`` or ``--resume``).
    """
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--algo", default=algo, help=f"one of {', '.join(algos)}")
    if resume:  # None: the run's own budget on --resume, ``budget`` for a new run
        ap.add_argument(
            "--budget", type=int, default=None,
            help=f"training episodes ({budget}); with --resume, a larger one extends the run",
        )  # fmt: skip
    else:
        ap.add_argument("--budget", type=int, default=budget, help=f"training episodes ({budget})")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--env-kwargs", default=None, help="env kwargs: JSON object or preset name")
    ap.add_argument("--options", default=None, help="algorithm settings (JSON object)")
    if seeds_per_candidate:
        ap.add_argument("--seeds-per-candidate", type=int, default=1, help="K reset seeds per step")
    ap.add_argument("--holdout", type=int, default=20, help="held-out episodes (20)")
    ap.add_argument("--holdout-every", type=int, default=None, help="held-out period (episodes)")
    ap.add_argument("--holdout-seed", type=int, default=0, help="held-out seed (0)")
    ap.add_argument("--no-progress", action="store_true")
    if resume:
        where = ap.add_mutually_exclusive_group(required=True)
        where.add_argument("--out", help="new run folder")
        where.add_argument(
            "--resume", metavar="DIR", help="continue the killed run in DIR (its own settings)"
        )
    else:
        ap.add_argument("--out", required=True, help="new run folder")
    return ap.parse_args(argv)


def cli_inputs(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The env kwargs (JSON or preset name) and algorithm options (JSON) of a command line.

    :param args: from :func:`parse_cli`.
    :raises ValueError: bad JSON or an unknown preset.
    """
    from nao_walk_runs.task import resolve_env_kwargs

    env_kwargs = resolve_env_kwargs(args.env_kwargs)
    return env_kwargs, json.loads(args.options) if args.options else None


def holdout_args(args: argparse.Namespace) -> dict[str, Any]:
    """The held-out settings of a command line, as keyword arguments of the config builders.

    :param args: from :func:`parse_cli`.
    """
    return {
        "holdout": args.holdout,
        "holdout_every": args.holdout_every,
        "holdout_seed": args.holdout_seed,
    }


def cli_main(prog: str, run: Callable[[], Mapping[str, Any]]) -> int:
    """Run a driver from its command line: errors as one line, the held-out result printed.

    :param prog: the name that prefixes an error.
    :param run: trains and returns ``best.json``'s content.
    :return: the exit status (2 on bad input).
    """
    try:
        best = run()
    except (ValueError, ImportError, RunError) as exc:  # JSONDecodeError is a ValueError
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    h = best.get("holdout")
    if h:
        print(
            f"held-out: {h['episodes'] - h['falls']}/{h['episodes']} without a fall, "
            f"distance {h['distance_mean_m']:.3f} m"
        )
    return 0
