"""``walter bench NAME``: speed measurements printed as ratios to a same-run baseline.

Benchmarks never assert wall-clock limits; they print numbers for a person to read.
Each entry of ``BENCHES`` names a module defining ``register(subparsers)``.
"""
from __future__ import annotations

import importlib

BENCHES: dict[str, str] = {
    "gridworld": "tools.bench.gridworld",
    "step": "tools.bench.step",
    "vision": "tools.bench.vision",
    "sink": "tools.bench.sink",
    "train": "tools.bench.train",
}


def register(sub) -> None:
    parser = sub.add_parser("bench", help="measure speed (steps per second, ratios)")
    bench_sub = parser.add_subparsers(dest="bench", metavar="BENCH", parser_class=type(parser))
    bench_sub.required = True
    for module in BENCHES.values():
        importlib.import_module(module).register(bench_sub)
