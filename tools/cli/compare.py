"""``walter compare RUN_DIR ...``: behaviour per task and reward estimates of train runs.

Prints the tables of ``tools.experiments.compare`` and, with ``--out DIR``, writes
``compare.json`` and ``compare.png`` (bars with 95 % CIs) there.
"""
from __future__ import annotations

OUTPUTS = ("compare.json", "compare.png")


def register(sub) -> None:
    parser = sub.add_parser(
        "compare", help="compare walter train runs: behaviour per task, reward estimates",
        description="Behaviour per task (initial = first --window episodes, learned = last "
                    "--window; a --policy random run gives one 'random' group) and the "
                    "reward estimates of one or more walter train runs.")
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="walter train output folders")
    parser.add_argument("--window", type=int, default=100,
                        help="episodes in the initial and learned groups (default: 100)")
    parser.add_argument("--labels", default=None,
                        help="comma-separated run labels (default: the folder names)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="also write compare.json and compare.png into DIR")
    parser.add_argument("--force", action="store_true",
                        help="replace the outputs in a non-empty --out (refused without it)")
    parser.set_defaults(func=run)


def run(args) -> int:
    from tools.experiments import io as wio  # noqa: PLC0415
    from tools.experiments import compare as tc  # noqa: PLC0415

    labels = [s.strip() for s in args.labels.split(",")] if args.labels is not None else None
    result = tc.compare(args.runs, window=args.window, labels=labels)
    if args.out is None:
        print(tc.format_table(result))
        return 0
    with wio.open_run_dir(args.out, force=args.force, outputs=OUTPUTS) as run_dir:
        print(tc.format_table(result))
        wio.write_json(run_dir / "compare.json", result)
        from tools.figures.compare import figure  # noqa: PLC0415  (matplotlib when writing)

        figure(result, run_dir / "compare.png")
    print(f"wrote {run_dir.path}/: compare.json compare.png")
    return 0
