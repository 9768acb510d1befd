"""Run endings say what to run next; an interrupted train run says how to resume it, and
that command works."""
from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tools.cli import train as train_cli
from tools.cli.hints import command, next_commands
from tools.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


def test_commands_are_quoted_and_comments_aligned():
    assert command("replay", "runs/my run") == "walter replay 'runs/my run'"
    text = next_commands([("walter a", "one"), ("walter bbb", "two")])
    assert text.splitlines() == ["next:", "  walter a    # one", "  walter bbb  # two"]


def test_no_resume_hint_before_the_run_folder_holds_a_checkpoint(tmp_path):
    args = argparse.Namespace(resume=None, out=str(tmp_path / "absent"))
    assert train_cli.on_interrupt(args) is None


def test_resume_hint_of_a_lockstep_run_names_its_out_folder(tmp_path):
    (tmp_path / "seed-3").mkdir()
    args = argparse.Namespace(resume=None, out=str(tmp_path))
    assert train_cli.on_interrupt(args) is None
    (tmp_path / "seed-3" / "checkpoint.npz").write_bytes(b"")
    assert train_cli.on_interrupt(args).endswith(command("train", "--resume", tmp_path))


@pytest.mark.slow
def test_sigterm_prints_the_resume_command_and_it_finishes_the_run(tmp_path):
    run = tmp_path / "my run"
    err = tmp_path / "stderr.txt"
    argv = ["train", "--perception", "privileged", "--scene", "small", "--episode-steps", "40",
            "--episodes", "400", "--record-every", "1", "--out", str(run)]
    with err.open("w") as stderr:
        proc = subprocess.Popen([sys.executable, "-m", "tools", *argv], cwd=ROOT,
                                env={**os.environ, "PYTHONPATH": str(ROOT)},
                                stdout=subprocess.DEVNULL, stderr=stderr)
        try:
            start = time.monotonic()
            # an episode being recorded: the loop (and its SIGTERM handler) is running
            while not list((run / ".recording").glob(".episode-*.tmp")):
                assert proc.poll() is None and time.monotonic() - start < 300
                time.sleep(0.01)
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=120) == 130
        finally:
            if proc.poll() is None:
                proc.kill()
    last = err.read_text().strip().splitlines()[-1]
    prefix = "walter train: the run is saved; continue it with: "
    assert last.startswith(prefix), last
    resume = shlex.split(last[len(prefix):])
    assert resume == ["walter", "train", "--resume", str(run)]
    done = json.loads((run / "summary.json").read_text())["episodes_done"]
    assert main([*resume[1:], "--episodes", str(done + 1)]) == 0   # the printed command works
    assert json.loads((run / "summary.json").read_text())["episodes_done"] == done + 1


class _HalfBuilt:
    """Like a rerun RecordingStream whose __init__ a signal cut short: its __del__ fails."""

    def __init__(self):
        raise KeyboardInterrupt

    def __del__(self):
        self.inner  # noqa: B018  (AttributeError: never set)


def test_the_interrupt_line_comes_after_what_the_interrupted_code_left_half_built(
        tmp_path, monkeypatch, capsys):
    # the unraisable __del__ error printed as CPython prints it (pytest would collect it)
    monkeypatch.setattr(sys, "unraisablehook",
                        lambda u: sys.stderr.write(f"Exception ignored: {u.exc_value!r}\n"))
    monkeypatch.setattr(train_cli, "run", lambda args: _HalfBuilt())
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.npz").write_bytes(b"")   # the hint needs a saved run
    assert main(["train", "--out", str(run)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert any("AttributeError" in line for line in err)   # it was finalised, and first
    assert err[-2:] == ["walter: interrupted", "walter train: the run is saved; continue it "
                        f"with: {command('train', '--resume', str(run))}"]
