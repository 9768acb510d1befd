"""The ``walter`` command line: one subcommand per module in ``COMMANDS``.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``func`` to a callable taking the parsed ``argparse.Namespace``. Command modules import
only their configs at the top; MuJoCo, dm_control, rerun and matplotlib load when a
command runs, so ``walter --help`` stays fast (tests/test_import_rules.py checks it).
A ``UserError`` prints as one line with exit status 2; any other exception is a bug and
keeps its traceback (``WALTER_DEBUG=1`` shows the traceback of user errors too).
After Ctrl-C / SIGTERM a command module's optional ``on_interrupt(args)`` line (how to
continue) follows ``walter: interrupted``.
"""
from __future__ import annotations

import gc
import importlib
import os
import sys

from modules.errors import UserError
from tools.cli.args import OneLineParser

# name -> module defining register(subparsers)
COMMANDS: dict[str, str] = {
    "gridworld": "tools.cli.gridworld",
    "bench": "tools.cli.bench",
    "scene": "tools.cli.scene",
    "eval-vision": "tools.cli.eval_vision",
    "replay": "tools.cli.replay",
    "train": "tools.cli.train",
    "eval-gaze": "tools.cli.eval_gaze",
    "compare": "tools.cli.compare",
    "irl": "tools.cli.irl",
    "sweep": "tools.cli.sweep",
}


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="walter",
        description="Modular reinforcement learning with global-reward credit assignment "
                    "(Rothkopf & Ballard 2010) on a MuJoCo humanoid and a grid world.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for module in COMMANDS.values():
        importlib.import_module(module).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``walter`` console script; returns the exit status."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    args = parser.parse_args(argv)
    interrupted = False
    try:
        status = args.func(args)
    except KeyboardInterrupt:
        interrupted = True
    except UserError as exc:  # bad input: one line; anything else is a bug with a traceback
        if os.environ.get("WALTER_DEBUG"):
            raise
        msg = " ".join(str(exc).split())
        sys.stderr.write(f"walter {args.command}: error: {msg}\n")
        return 2
    if interrupted:
        return _interrupted(args)
    return int(status or 0)


def _interrupted(args) -> int:
    """The last words after Ctrl-C / SIGTERM, outside the ``except`` block: by now the
    interrupt's traceback is gone, and ``gc.collect()`` finalises what the interrupted
    code left half-built (e.g. a rerun ``RecordingStream`` whose ``__init__`` the signal
    cut short, whose ``__del__`` complains), so the resume line stays the last one."""
    gc.collect()
    sys.stderr.write("walter: interrupted\n")
    hint = getattr(importlib.import_module(COMMANDS[args.command]), "on_interrupt", None)
    line = hint(args) if hint is not None else None
    if line:
        sys.stderr.write(f"walter {args.command}: {line}\n")
    sys.stderr.flush()
    return 130


if __name__ == "__main__":
    sys.exit(main())
