"""``walter eval-gaze``: uncertainty vs round-robin vs random gaze (paper Fig. 3B) —
the experiment is ``tools.experiments.eval_gaze``."""
from __future__ import annotations

from tools.cli.args import add_dataclass_args, dataclass_from_args
from tools.cli.hints import command, next_commands
from tools.experiments.eval_gaze import DEFAULT_OUT, EvalGazeConfig

def register(sub) -> None:
    parser = sub.add_parser(
        "eval-gaze", help="compare uncertainty / round-robin / random gaze (paper Fig. 3B)",
        description="Runs the gaze schedulers on the same scenes with the same fixed module "
                    "Q tables over seeds, episodes and noise levels; writes gaze.json, "
                    "fig3b.png and fixations.png into --out.")
    add_dataclass_args(parser, EvalGazeConfig)
    parser.add_argument("--policy", metavar="RUN_DIR", default=None,
                        help="a walter train run folder whose checkpoint.npz holds the Q tables "
                             "(default: train one with oracle credit first, in OUT/policy)")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--force", action="store_true",
                        help="replace the outputs in a non-empty --out (refused without it)")
    parser.set_defaults(func=run)


OUTPUTS = ("gaze.json", "fig3b.png", "fixations.png", "run.rrd")
"""What eval-gaze writes into --out (and, without --policy, the trained policy/ run)."""


def run(args) -> int:
    cfg = dataclass_from_args(EvalGazeConfig, args)
    from scenes.spec import load_spec  # noqa: PLC0415
    from tools.experiments import gl  # noqa: PLC0415
    from tools.experiments import io as wio  # noqa: PLC0415
    from tools.experiments.eval_gaze import evaluate, load_policy  # noqa: PLC0415

    q = load_policy(args.policy) if args.policy is not None else None
    wio.check_new_run_dir(args.out, force=args.force)
    gl.require_rendering()   # fixations.png is always rendered
    from scenes.appearance import vision_config  # noqa: PLC0415

    vision_config(load_spec(cfg.scene))  # fixations.png runs the visual routines
    outputs = OUTPUTS + (("policy",) if args.policy is None else ())
    with wio.open_run_dir(args.out, force=args.force, outputs=outputs) as run_dir:
        summary = evaluate(cfg, run_dir.path, q=q, policy=args.policy)
    print(format_table(summary))
    print(f"wrote {run_dir.path}/: gaze.json fig3b.png fixations.png run.rrd")
    print(next_commands([(command("replay", run_dir.path), "per-episode rewards in the Rerun viewer")]))
    return 0



def format_table(summary: dict) -> str:
    """Reward per step (mean ± ci95) per noise level and scheduler."""
    res = summary["results"]
    scheds = list(next(iter(res.values())))
    lines = ["reward per step (mean ± 95% CI)", f"{'noise':>6}  " + "  ".join(f"{s:>17}" for s in scheds)]
    for noise, block in res.items():
        cells = [f"{block[s]['reward_per_step']['mean']:.4f} ± {block[s]['reward_per_step']['ci95']:.4f}"
                 for s in scheds]
        lines.append(f"{noise:>6}  " + "  ".join(f"{c:>17}" for c in cells))
    return "\n".join(lines)
