"""``walter gridworld``: the paper's Fig. 6 — credit rules compared on the grid world."""
from __future__ import annotations

import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np
from tqdm import tqdm

import credit
from tools.cli.args import add_dataclass_args, dataclass_from_args
from tools.cli.hints import command, next_commands
from tools.experiments import io as wio
from tools.experiments.gridworld import GridRunConfig, run_all
from modules.errors import UserError

OUTPUTS = ("metrics.json", "fig6.png", "run.rrd")

CURVES = ("reward_per_step", "rms_reward_error", "rms_value_error", "rms_value_error_optimal")


def register(sub) -> None:
    parser = sub.add_parser(
        "gridworld", help="compare credit-assignment rules on the predator/food grid world (Fig. 6)",
        description="Runs every learner for every seed on the Singh & Cohn grid world with "
                    "only the global reward, and writes metrics.json, fig6.png and run.rrd.")
    add_dataclass_args(parser, GridRunConfig)
    parser.add_argument("--out", default="runs/gridworld", help="output folder (default: runs/gridworld)")
    parser.add_argument("--force", action="store_true",
                        help="replace the outputs in a non-empty --out (refused without it)")
    parser.set_defaults(func=run)


def run_with_progress(cfg: GridRunConfig, *, show_progress: bool = True) -> dict:
    """``run_all`` with a progress bar on stderr (episodes summed over runs)."""
    total = cfg.episodes * len(cfg.runs())
    with tqdm(total=total, desc="gridworld", unit="ep", disable=not show_progress,
              file=sys.stderr, dynamic_ncols=True, unit_scale=True) as bar:
        return run_all(cfg, progress=bar.update)


REWARD_POINTS = 2000
"""about this many points on the stored reward curve"""


def reward_blocks(cfg: GridRunConfig) -> np.ndarray:
    """First episode (0-based) of each block the stored reward curve averages over: blocks
    of ``episodes // 2000`` episodes (1 for runs up to 4000 episodes), the last one longer."""
    width = max(1, cfg.episodes // REWARD_POINTS)
    return np.arange(0, cfg.episodes - width + 1, width)


def _block_means(x: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return np.add.reduceat(x, starts) / np.diff(np.append(starts, len(x)))


def summarise(cfg: GridRunConfig, results: dict) -> dict:
    """metrics.json content: config, per-seed curves (the reward per step averaged over
    the blocks starting at ``reward_block_starts``), ``final``/``early``/``mean`` blocks
    (computed from the per-episode curves)."""
    from tools.experiments.stats import mean_ci95   # scipy: imported only when a run summarises
    evals = cfg.eval_episodes()
    k = cfg.world.n_active
    starts = reward_blocks(cfg)
    out = {"config": dataclasses.asdict(cfg), "eval_episodes": evals.tolist(),
           "reward_block_starts": starts.tolist(),
           "max_active_modules": k, "curves": {}, "final": {}, "early": {}, "mean": {},
           "converges": {}, "mean_estimate_on_paid": {},
           "configured_reward": {"food": cfg.food_reward, "predator": cfg.predator_reward}}
    for name in cfg.learners:
        rule = credit.make_rule(name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out["converges"][name] = credit.check_convergence(rule, k)
        per_seed = [results[(name, s)] for s in cfg.seeds]
        out["curves"][name] = {c: [r[c].tolist() for r in per_seed] for c in CURVES[1:]}
        out["curves"][name]["reward_per_step"] = [_block_means(r["reward_per_step"], starts).tolist()
                                                  for r in per_seed]
        out["mean_estimate_on_paid"][name] = {
            kind: mean_ci95([r["mean_estimate_on_paid"][kind] for r in per_seed])
            for kind in ("food", "predator")}
        for block, pick in (("final", _last_tenth), ("early", _first_tenth), ("mean", _all)):
            out[block][name] = {c: mean_ci95([pick(r[c]) for r in per_seed]) for c in CURVES}
    return out


def _span(n: int) -> int:
    return max(1, int(round(0.1 * n)))


def _first_tenth(x) -> float:
    x = np.asarray(x)
    return float(x[: _span(len(x))].mean())


def _last_tenth(x) -> float:
    x = np.asarray(x)
    return float(x[-_span(len(x)):].mean())


def _all(x) -> float:
    return float(np.mean(x))


def write_outputs(cfg: GridRunConfig, results: dict, out: Path) -> dict:
    from tools.figures import gridworld as figures
    from tools.recording.sink import RerunSink

    metrics = summarise(cfg, results)
    evals = np.asarray(metrics["eval_episodes"])
    curves = {name: {c: np.asarray([results[(name, s)][c] for s in cfg.seeds]) for c in CURVES}
              for name in cfg.learners}                      # per-episode rewards for the figure
    figures.fig6(curves, np.arange(1, cfg.episodes + 1), evals, out / "fig6.png", title=figures.title(cfg))
    blocks = np.asarray(metrics["reward_block_starts"]) + 1
    with RerunSink(out / "run.rrd", application_id="walter_gridworld", blueprint=None) as sink:
        sink.log_config(metrics["config"])
        for name, c in curves.items():
            stored = np.asarray(metrics["curves"][name]["reward_per_step"])
            sink.log_curves(f"gridworld/{name}", "episode", blocks,
                            {"reward_per_step": stored.mean(axis=0)})
            sink.log_curves(f"gridworld/{name}", "episode", evals,
                            {key: c[key].mean(axis=0) for key in CURVES[1:]})
    wio.write_json(out / "metrics.json", metrics)
    return metrics


def run(args) -> int:
    cfg = dataclass_from_args(GridRunConfig, args)
    if cfg.seed < 0:
        raise UserError(f"seed={cfg.seed!r}: must be an integer >= 0")
    with wio.open_run_dir(args.out, force=args.force, outputs=OUTPUTS) as run_dir, \
            wio.sigterm_as_interrupt():
        return _run(cfg, run_dir.path)


def _run(cfg: GridRunConfig, out: Path) -> int:
    k = cfg.world.n_active
    for name in cfg.learners:
        rule = credit.make_rule(name)
        if isinstance(rule, credit.ConstantBeta) and not credit.converges(rule.beta, k):
            print(f"warning: {name}: (k - 1) * beta >= 1 for k = {k} active modules; "
                  "it is run anyway and flagged in metrics.json", file=sys.stderr)
    if set(cfg.active_foods) == {3}:
        print("note: with exactly 3 foods + 1 predator per episode the food/predator split of G "
              "is not identifiable (see docs/gridworld.md)", file=sys.stderr)
    results = run_with_progress(cfg)
    metrics = write_outputs(cfg, results, out)
    print(format_table(metrics))
    print(f"wrote {out / 'metrics.json'}, {out / 'fig6.png'}, {out / 'run.rrd'}")
    print(next_commands([(command("replay", out), "the learning curves in the Rerun viewer")]))
    return 0


def format_table(metrics: dict) -> str:
    """Early → final (first → last tenth of each curve, mean over seeds) per learner."""
    heads = ("reward/step", "reward error", "value error", "vs Q*")
    rows = [f"{'learner':>10}  " + "  ".join(f"{h + ' early→final':>25}" for h in heads)]
    for name in metrics["final"]:
        cells = []
        for c in CURVES:
            e, f = metrics["early"][name][c]["mean"], metrics["final"][name][c]["mean"]
            cells.append(f"{e:10.3f} → {f:<10.3f}")
        flag = "" if metrics["converges"][name] else "  (k-1)β ≥ 1"
        rows.append(f"{name:>10}  " + "  ".join(f"{c:>25}" for c in cells) + flag)
    return "\n".join(rows)
