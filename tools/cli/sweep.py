"""``walter sweep SPEC.toml --out DIR``: a grid of train / gridworld / eval-gaze runs on Ray.

See ``tools.experiments.sweep`` (driver, outputs) and ``tools.experiments.sweep_spec``
(the spec format). Prints progress over cells on stderr and, at the end, the groups'
headline metrics (mean ± 95 % CI over seeds).
"""
from __future__ import annotations

import shlex
import sys
from pathlib import Path

from tools.cli.hints import command, next_commands


def register(sub) -> None:
    parser = sub.add_parser(
        "sweep", help="run a grid of train / gridworld / eval-gaze runs on Ray, aggregated over seeds",
        description="Expands SPEC.toml (command, [base] options, [grid] lists, optional "
                    "[zip] lists) into cells, runs each as a Ray task writing an ordinary "
                    "run folder DIR/cells/<name>/, and writes DIR/sweep.json (every cell; "
                    "mean and 95%% CI per group of cells that differ only in the seed) and "
                    "DIR/sweep.png. Ray runs locally (one worker per core) unless --address.")
    parser.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (TOML)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="output folder (must be new or empty, unless --resume)")
    parser.add_argument("--address", default=None, metavar="HOST:PORT",
                        help="connect to the Ray cluster of `ray start --head` there "
                             "(default: start Ray on this machine)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the sweep in DIR: finished cells are kept, interrupted "
                             "train cells continue from their checkpoints")
    parser.add_argument("--max-parallel", type=int, default=None, metavar="N",
                        help="cells running at once (default: the cluster's CPUs / CPUs per cell)")
    parser.set_defaults(func=run)


def run(args) -> int:
    from tools.experiments import sweep as sw  # noqa: PLC0415  (ray only when sweeping)

    sweep = sw.load_sweep(args.spec)
    bar = _Bar()
    try:
        result = sw.run_sweep(sweep, args.out, address=args.address, resume=args.resume,
                              max_parallel=args.max_parallel, progress=bar.update)
    finally:
        bar.close()
    print(format_table(result, sw.headline(sweep.command, result)))
    c = result["counts"]
    print(f"{c['done']} cells done, {c['failed']} failed; wrote {args.out}/: sweep.json "
          f"sweep.png cells/")
    done = [cell["name"] for cell in result["cells"] if cell["status"] == "done"]
    rows = [(command("replay", f"{args.out}/cells/{done[0]}"), "a cell's recording")] if done else []
    if sweep.command == "train" and done:
        rows.append((f"{command('compare')} {shlex.quote(args.out)}/cells/*",
                     "behaviour and estimates of every cell"))
    if rows:
        print(next_commands(rows))
    for cell in result["cells"]:
        if cell["status"] == "failed":
            print(f"failed: {cell['name']}: {cell['error']}", file=sys.stderr)
    return 1 if c["failed"] else 0


def on_interrupt(args) -> str | None:
    """After Ctrl-C / SIGTERM: how to continue, once the sweep folder exists."""
    if not (Path(args.out) / "spec.json").is_file():
        return None
    return ("finished cells are kept; continue with: "
            f"{command('sweep', args.spec, '--out', args.out, '--resume')}")


class _Bar:
    """tqdm over cells on stderr: done/running/failed and an ETA from this run's rate."""

    def __init__(self) -> None:
        self.bar = None

    def update(self, p) -> None:
        from tqdm import tqdm  # noqa: PLC0415

        if self.bar is None:
            # smoothing=0: the ETA uses the mean rate of this invocation (cells end in bursts)
            self.bar = tqdm(total=p.total, initial=p.skipped, desc="sweep", unit="cell",
                            file=sys.stderr, dynamic_ncols=True, smoothing=0)
        self.bar.set_postfix(done=p.done, running=p.running, failed=p.failed, refresh=False)
        self.bar.update(p.done + p.failed - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _f(m: dict | None) -> str:
    if not m or m.get("mean") is None:
        return "–"
    ci = m.get("ci95")
    return f"{m['mean']:.3f} ± {ci:.3f}" if ci is not None else f"{m['mean']:.3f}"


def format_table(result: dict, metrics: list[str]) -> str:
    """One row per group (label, n), one column per headline metric: mean ± 95 % CI."""
    groups = result["groups"]
    if not groups:
        return "no finished cells"
    width = max(12, *(len(g["label"]) for g in groups))
    lines = ["mean ± 95% CI over the cells of each group (cells that differ only in seed)"]
    for name in metrics:
        lines.append(f"  {name}")
        for g in groups:
            lines.append(f"    {g['label']:<{width}}  n={g['n']:<3} {_f(g['metrics'].get(name))}")
    return "\n".join(lines)
