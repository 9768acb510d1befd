"""The ``walter`` command line — the only part of walter that parses arguments or prints
tables. One module per command (``tools/cli/<command>.py``), each with ``register``."""
from tools.cli.main import main

__all__ = ["main"]
