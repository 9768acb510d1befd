"""``walter train``: the walkway experiment (paper Figs. 8–9) — see tools/train.py."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from modules.constants import MODULES
from tools.cli.args import add_dataclass_args, dataclass_from_args
from tools.cli.hints import command, next_commands
from tools.experiments.train import TrainConfig, train
from modules.errors import UserError

DEFAULT_OUT = "runs/train"


def register(sub) -> None:
    parser = sub.add_parser(
        "train", help="learn the walkway from global reward alone (paper Figs. 8, 9)",
        description="A humanoid walks procedural sidewalks; litter, obstacle and walkway "
                    "modules learn their rewards from the global reward of the active ones. "
                    "Writes config.json, summary.json, checkpoint.npz, run.rrd, fig8.png, "
                    "fig9.png, learning.png into --out. Defaults take ~8 minutes on a free core.")
    add_dataclass_args(parser, TrainConfig)
    parser.add_argument("--out", default=None, help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--resume", metavar="DIR", default=None,
                        help="continue the interrupted run in DIR (its config; only --episodes "
                             "may change)")
    parser.add_argument("--force", action="store_true",
                        help="start afresh in a non-empty --out, replacing the run there "
                             "(without it a non-empty --out is refused)")
    parser.set_defaults(func=run)


def _given(args) -> dict:
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    return {k: v for k, v in vars(args).items() if k in names}


def run(args) -> int:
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
        summary = train(cfg, args.resume, resume=True)
        out = args.resume
    else:
        cfg = dataclass_from_args(TrainConfig, args)
        out = DEFAULT_OUT if args.out is None else args.out
        summary = train(cfg, out, force=args.force)
    print(format_table(summary))
    print(f"wrote {out}/: config.json summary.json checkpoint.npz run.rrd fig8.png fig9.png "
          "learning.png" + (" trajectories.parquet" if summary["config"].get("trajectories") else ""))
    print(next_commands([(command("replay", out), "the recording in the Rerun viewer"),
                         (command("compare", out), "behaviour per task and reward estimates"),
                         (command("train", "--resume", out, "--episodes", 2 * summary["episodes_done"]),
                          f"the same run, on to {2 * summary['episodes_done']} episodes")]))
    return 0


def on_interrupt(args) -> str | None:
    """After Ctrl-C / SIGTERM: how to continue, once the run folder holds a checkpoint."""
    out = args.resume or args.out or DEFAULT_OUT
    if not (Path(out) / "checkpoint.npz").is_file():
        return None
    return f"the run is saved; continue it with: {command('train', '--resume', out)}"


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
