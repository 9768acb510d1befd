"""What to run next: the lines a command prints when it ends, or is interrupted.

A command module may define ``on_interrupt(args) -> str | None``; ``tools.cli.main``
prints its line on stderr after Ctrl-C / SIGTERM (e.g. how to resume).
"""
from __future__ import annotations

import shlex
from collections.abc import Sequence


def command(*words: object) -> str:
    """``walter WORD ...`` with each word quoted for a POSIX shell (paths with spaces)."""
    return " ".join(["walter", *(shlex.quote(str(w)) for w in words)])


def next_commands(rows: Sequence[tuple[str, str]]) -> str:
    """``next:`` then one line per (command, what it does), the comments aligned."""
    width = max(len(cmd) for cmd, _ in rows)
    return "\n".join(["next:", *(f"  {cmd:<{width}}  # {what}" for cmd, what in rows)])
