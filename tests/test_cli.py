import subprocess
import sys


def test_help_lists_commands():
    out = subprocess.run([sys.executable, "-m", "tools", "--help"], capture_output=True, text=True)
    assert out.returncode == 0
    assert "bench" in out.stdout


def test_unknown_command_is_one_line_exit_2():
    out = subprocess.run([sys.executable, "-m", "tools", "nonsense"], capture_output=True, text=True)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1
    assert "nonsense" in out.stderr
