"""``walter train``: the walkway experiment (paper Figs. 8–9) — see tools/train.py."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from modules.constants import MODULES
from tools.cli.args import add_dataclass_args, dataclass_from_args
from tools.cli.hints import command, next_commands
from tools.experiments.train import TrainConfig, parse_seeds, seed_folders, train, train_seeds
from modules.errors import UserError

DEFAULT_OUT = "runs/train"


def register(sub) -> None:
    parser = sub.add_parser(
        "train", help="learn the walkway from global reward alone (paper Figs. 8, 9)",
        description="A humanoid walks procedural sidewalks; litter, obstacle and walkway "
                    "modules learn their rewards from the global reward of the active ones. "
                    "Writes config.json, summary.json, checkpoint.npz, run.rrd, fig8.png, "
                    "fig9.png, learning.png into --out. Defaults take ~10–14 minutes on a free core.")
    add_dataclass_args(parser, TrainConfig)
    parser.add_argument("--out", default=None, help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--resume", metavar="DIR", default=None,
                        help="continue the interrupted run in DIR (its config; only --episodes "
                             "may change); a DIR of seed-<s>/ folders (--seeds) resumes them all")
    parser.add_argument("--force", action="store_true",
                        help="start afresh in a non-empty --out, replacing the run there "
                             "(without it a non-empty --out is refused); with --seeds, in "
                             "each --out/seed-<s>/")
    parser.add_argument("--seeds", metavar="S,S,...", default=None,
                        help="independent runs of these seeds in one process, in lock-step "
                             "(vectorised over runs in privileged/truth perception); run s "
                             "writes --out/seed-<s>/, exactly what --seed s would write")
    parser.set_defaults(func=run)


def _given(args) -> dict:
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    return {k: v for k, v in vars(args).items() if k in names}


def run(args) -> int:
    seeds = parse_seeds(args.seeds)
    if seeds is not None and "seed" in _given(args):
        raise UserError("--seed with --seeds: give one run's --seed or the lock-step --seeds")
    if args.resume is not None:
        if args.out is not None and args.out != args.resume:
            raise UserError(f"--out {args.out!r} with --resume {args.resume!r}: a resumed run "
                             "writes into its own folder; drop --out")
        extra = sorted(k for k in _given(args) if k != "episodes")
        if extra:
            raise UserError(f"--resume takes the run's saved config; only --episodes may be "
                             f"given, not --{extra[0].replace('_', '-')}")
        cfg = None
        if "episodes" in _given(args):
            cfg = TrainConfig(episodes=args.episodes)  # only its episodes field is used
        if args.force:
            raise UserError("--resume with --force: a resumed run keeps its folder; drop --force")
        out = args.resume
        if seeds is not None or not (Path(out) / "config.json").exists() and any(
                (f / "config.json").exists() for f in seed_folders(out)):
            return _report(train_seeds(cfg, seeds, out, resume=True), out)
        summary = train(cfg, args.resume, resume=True)
    else:
        cfg = dataclass_from_args(TrainConfig, args)
        out = DEFAULT_OUT if args.out is None else args.out
        if seeds is not None:
            return _report(train_seeds(cfg, seeds, out, force=args.force), out)
        summary = train(cfg, out, force=args.force)
    print(format_table(summary))
    print(f"wrote {out}/: {_outputs(summary)}")
    print(next_commands([(command("replay", out), "the recording in the Rerun viewer"),
                         (command("compare", out), "behaviour per task and reward estimates"),
                         (command("train", "--resume", out, "--episodes", 2 * summary["episodes_done"]),
                          f"the same run, on to {2 * summary['episodes_done']} episodes")]))
    return 0


def on_interrupt(args) -> str | None:
    """After Ctrl-C / SIGTERM: how to continue, once the run folder (or, with --seeds, a
    seed folder) holds a checkpoint."""
    out = args.resume or args.out or DEFAULT_OUT
    if not (Path(out) / "checkpoint.npz").is_file() and not any(
            (f / "checkpoint.npz").is_file() for f in seed_folders(out)):
        return None
    return f"the run is saved; continue it with: {command('train', '--resume', out)}"


OUTPUTS = "config.json summary.json checkpoint.npz run.rrd fig8.png fig9.png learning.png"


def _outputs(summary: dict) -> str:
    return OUTPUTS + (" trajectories.parquet" if summary["config"].get("trajectories") else "")


def _report(summaries: dict, out) -> int:
    for seed, summary in summaries.items():
        print(f"seed {seed}: " + format_table(summary))
    print(format_over_seeds(summaries))
    print(f"wrote {out}/seed-<s>/ for seeds {','.join(map(str, summaries))}: "
          f"{_outputs(next(iter(summaries.values())))}")
    folders = [str(Path(out) / f"seed-{s}") for s in summaries]
    done = min(s["episodes_done"] for s in summaries.values())
    print(next_commands([(command("replay", folders[0]), "one seed's recording in the Rerun viewer"),
                         (command("compare", *folders), "behaviour and estimates, seed by seed"),
                         (command("train", "--resume", out, "--episodes", 2 * done),
                          f"the same runs, on to {2 * done} episodes")]))
    return 0


def format_over_seeds(summaries: dict) -> str:
    """Mean r̂ on paid pairs per module over the seeds, with the 95% Student-t interval."""
    from tools.experiments.stats import mean_ci95  # noqa: PLC0415

    lines = [f"over {len(summaries)} seeds: mean r̂ on paid pairs [95% CI], configured"]
    for m in MODULES:
        est = mean_ci95([s["reward_estimates"][m]["mean_estimate_on_paid"]
                         for s in summaries.values()])
        conf = next(iter(summaries.values()))["reward_estimates"][m]["configured_reward"]
        lines.append(f"{m:>9}  {_f(est['mean'])} ± {_f(est['ci95'])}  {conf:g}")
    return "\n".join(lines)


def _f(x, fmt="{:.3f}") -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def format_table(summary: dict) -> str:
    """The reward_estimates block as a text table."""
    lines = [f"{summary['episodes_done']} episodes, learner {summary['config']['learner']}",
             f"{'module':>9}  {'norm. RMS error initial → final':>32}  "
             f"{'mean r̂ on paid':>15}  {'configured':>10}"]
    for m in MODULES:
        b = summary["reward_estimates"][m]
        lines.append(f"{m:>9}  {_f(b['normalised_rms_error_initial']):>14} → "
                     f"{_f(b['normalised_rms_error']):<15}  {_f(b['mean_estimate_on_paid']):>15}"
                     f"  {b['configured_reward']:>10g}")
    return "\n".join(lines)
