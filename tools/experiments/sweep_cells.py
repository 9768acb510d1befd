"""What ``walter sweep`` can run in a cell: one entry per command in ``CELL_COMMANDS``.

Each entry names the command's config dataclass, the options it takes besides the config
(``extras``), the keys that carry its seed (cells that differ only there form a group),
how to run one cell into an ordinary run folder, how to read the cell's headline metrics
back from that folder, and how many CPUs a cell needs. A cell calls the library function
behind the command (never a subprocess of the CLI); the three ``_*_impl`` adapters are
the only places that know where those functions live.

Metric names are paths into the command's own output file, joined with ``.``:
``train`` (summary.json): ``reward_estimates.<module>.<field>`` and
``behaviour.<initial|learned>.<task>`` (``tools.experiments.compare.behaviour`` over the
first / last tenth of the episodes, at least one); ``gridworld`` (metrics.json):
``final|early.<learner>.<curve>.mean`` and ``mean_estimate_on_paid.<learner>.<kind>.mean``
(means over the cell's own seeds); ``eval-gaze`` (gaze.json):
``results.<level>.<scheduler>.<metric>.mean`` (including the paired differences
``uncertainty_minus_this_reward_per_step``) and ``…fixation_share.<module>``.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any, Callable

from modules.errors import UserError


@dataclasses.dataclass(frozen=True)
class CellCommand:
    """How the sweep runs one command (see module docstring)."""

    config_cls: Callable[[], type]
    """returns the command's frozen config dataclass (imported lazily)"""
    extras: tuple[str, ...]
    """options of the command that are not config fields (e.g. eval-gaze's policy)"""
    seed_keys: tuple[str, ...]
    """config keys left out of a group's config: cells differing only there are seeds"""
    run: Callable[[Any, dict, Path, bool], None]
    """run(cfg, extras, cell_dir, resume): write the run folder (resume: continue it)"""
    metrics: Callable[[Path], dict[str, float | None]]
    """headline metrics of a finished run folder (None = no data, e.g. NaN)"""
    headline: Callable[[list[str]], list[str]]
    """metric names to plot in sweep.png, chosen from the names present"""
    cpus: Callable[[Any], int] = lambda cfg: 1
    """CPUs one cell uses (the Ray task asks for that many)"""
    resumable: bool = False
    """an interrupted cell continues from its folder (else it restarts from scratch)"""
    references: Callable[[dict], dict[str, float]] = lambda config: {}
    """target values of some metrics for a group config (drawn as dashes in sweep.png)"""
    runs: Callable[[Path], list[Path]] = lambda out: [out]
    """the run folders a cell writes (a train cell with ``seeds``: its ``seed-<s>/`` folders);
    each is one sample of its group"""
    check_extras: Callable[[dict], None] = lambda extras: None
    """validates the extras of a cell before anything runs (UserError)"""


# -- adapters: where the command functions live today (one line each to move) ---------------
def _train_impl():
    from tools.experiments.train import TrainConfig, train  # noqa: PLC0415
    return TrainConfig, train


def _gridworld_impl():
    from tools.cli.gridworld import write_outputs  # noqa: PLC0415
    from tools.experiments.gridworld import GridRunConfig, run_all  # noqa: PLC0415
    return GridRunConfig, run_all, write_outputs


def _eval_gaze_impl():
    from tools.experiments.eval_gaze import EvalGazeConfig, evaluate, load_policy  # noqa: PLC0415
    return EvalGazeConfig, evaluate, load_policy


# -- helpers ------------------------------------------------------------------------------
def _number(x) -> float | None:
    """A finite float, or None (JSON has no NaN)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x) if math.isfinite(x) else None


def _flatten(obj, prefix: str, keep: Callable[[str], bool]) -> dict[str, float | None]:
    """Dotted paths of the numeric leaves of ``obj`` for which ``keep(leaf key)``."""
    out: dict[str, float | None] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            path = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict):
                out.update(_flatten(v, path, keep))
            elif keep(str(k)) and (v is None or isinstance(v, (int, float))) \
                    and not isinstance(v, bool):
                out[path] = _number(v)
    return out


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text())


# -- train ----------------------------------------------------------------------------------
def _train_seeds(extras: dict) -> list[int] | None:
    """The cell's ``seeds`` ("0,1,2": lock-step runs, ``walter train --seeds``) or None."""
    from tools.experiments.train import parse_seeds  # noqa: PLC0415

    return parse_seeds(extras.get("seeds"), field="seeds =")


def _train_run(cfg, extras: dict, out: Path, resume: bool) -> None:
    seeds = _train_seeds(extras)
    if seeds is None:
        _, train = _train_impl()
        train(cfg, out, resume=resume, show_progress=False)
        return
    from tools.experiments.train import train_seeds  # noqa: PLC0415

    train_seeds(cfg, seeds, out, resume=resume, show_progress=False)


def _train_runs(out: Path) -> list[Path]:
    """A single run's folder, or the seed-<s>/ folders of a lock-step cell (seed order)."""
    folders = sorted((p for p in out.glob("seed-*") if p.is_dir()),
                     key=lambda p: int(p.name.split("-", 1)[1]) if p.name[5:].isdigit() else -1)
    return folders or [out]


_TRAIN_SKIP = {"configured_reward", "first_checkpoint_episode"}


def _train_metrics(out: Path) -> dict[str, float | None]:
    from tools.experiments.compare import behaviour  # noqa: PLC0415

    summary = _read_json(out / "summary.json")
    metrics = _flatten({"reward_estimates": summary["reward_estimates"]}, "",
                       lambda k: k not in _TRAIN_SKIP)
    rows = summary["episodes"]
    w = max(1, round(len(rows) / 10))
    for group, part in (("initial", rows[:w]), ("learned", rows[len(rows) - w:])):
        for key, block in behaviour(part).items():
            metrics[f"behaviour.{group}.{key}"] = _number(block["mean"])
    return metrics


def _train_headline(names: list[str]) -> list[str]:
    from modules.constants import MODULES  # noqa: PLC0415

    want = [f"reward_estimates.{m}.normalised_rms_error" for m in MODULES]
    want += [f"reward_estimates.{m}.mean_estimate_on_paid" for m in MODULES]
    want += [f"behaviour.learned.{k}" for k in
             ("litter_collected", "obstacles_hit", "on_walkway_fraction")]
    return [n for n in want if n in names]


def _train_references(config: dict) -> dict[str, float]:
    from tools.experiments.runstate import parse_rewards  # noqa: PLC0415

    rewards = parse_rewards(config["rewards"])
    return {f"reward_estimates.{m}.mean_estimate_on_paid": r for m, r in rewards.items()}


# -- gridworld ------------------------------------------------------------------------------
def _gridworld_run(cfg, extras: dict, out: Path, resume: bool) -> None:
    from tools.experiments import io as wio  # noqa: PLC0415

    _, run_all, write_outputs = _gridworld_impl()
    with wio.open_run_dir(out) as run_dir:
        write_outputs(cfg, run_all(cfg), run_dir.path)


def _gridworld_metrics(out: Path) -> dict[str, float | None]:
    m = _read_json(out / "metrics.json")
    blocks = {k: m[k] for k in ("final", "early", "mean_estimate_on_paid")}
    return _flatten(blocks, "", lambda k: k == "mean")


def _gridworld_headline(names: list[str]) -> list[str]:
    return [n for n in names if n.startswith("final.")][:12]


# -- eval-gaze ------------------------------------------------------------------------------
def _eval_gaze_run(cfg, extras: dict, out: Path, resume: bool) -> None:
    from tools.experiments import io as wio  # noqa: PLC0415

    _, evaluate, load_policy = _eval_gaze_impl()
    policy = extras.get("policy")
    tables = load_policy(policy) if policy is not None else None  # on the worker's file system
    with wio.open_run_dir(out) as run_dir:
        evaluate(cfg, run_dir.path, tables=tables, policy=policy, show_progress=False)


def _eval_gaze_metrics(out: Path) -> dict[str, float | None]:
    results = _read_json(out / "gaze.json")["results"]
    flat = _flatten({"results": results}, "", lambda k: k not in ("ci95", "n_episodes"))
    return {k: v for k, v in flat.items()
            if k.endswith(".mean") or ".fixation_share." in k}


def _eval_gaze_headline(names: list[str]) -> list[str]:
    return [n for n in names if n.endswith(".reward_per_step.mean")
            or n.endswith(".uncertainty_minus_this_reward_per_step.mean")][:12]


CELL_COMMANDS: dict[str, CellCommand] = {
    "train": CellCommand(config_cls=lambda: _train_impl()[0], extras=("seeds",),
                         seed_keys=("seed", "seeds"), run=_train_run, metrics=_train_metrics,
                         headline=_train_headline, resumable=True, references=_train_references,
                         runs=_train_runs, check_extras=_train_seeds),
    "gridworld": CellCommand(config_cls=lambda: _gridworld_impl()[0], extras=(),
                             seed_keys=("seed", "seeds"), run=_gridworld_run,
                             metrics=_gridworld_metrics, headline=_gridworld_headline,
                             cpus=lambda cfg: int(cfg.workers)),
    "eval-gaze": CellCommand(config_cls=lambda: _eval_gaze_impl()[0], extras=("policy",),
                             seed_keys=("seeds",), run=_eval_gaze_run,
                             metrics=_eval_gaze_metrics, headline=_eval_gaze_headline),
}


def cell_command(name: str) -> CellCommand:
    """The registry entry of ``name``; UserError listing the commands otherwise."""
    try:
        return CELL_COMMANDS[name]
    except (KeyError, TypeError):
        raise UserError(f"command={name!r}: not a sweepable command; allowed: "
                        f"{', '.join(CELL_COMMANDS)}") from None
