"""DESIGN.md import rules: the numeric cores stay free of MuJoCo, dm_control and rerun."""
import subprocess
import sys

import pytest

PURE = ["credit", "modules.sarsa", "modules.arbitration", "modules.activation", "modules.discretize",
        "scenes.layout", "scenes.gridworld", "tools.experiments.gridworld"]


@pytest.mark.parametrize("module", PURE)
def test_numeric_core_imports_no_simulator_or_viewer(module):
    code = (f"import sys, importlib; importlib.import_module({module!r}); "
            "bad = sorted(m for m in ('mujoco', 'dm_control', 'rerun', 'cv2') if m in sys.modules); "
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"{module} pulls in {out.stdout.strip()}"


def test_vision_uses_opencv_but_not_mujoco():
    code = ("import sys, modules.vision; "
            "print(','.join(m for m in ('mujoco', 'dm_control', 'rerun') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
