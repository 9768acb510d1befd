"""DESIGN.md import rules, as tests: the numeric cores stay free of MuJoCo, dm_control,
rerun and OpenCV; each tools/ subpackage keeps its one rule; --help loads no simulator."""
import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("avatar", "credit", "modules", "scenes", "tools")
HEAVY = ("mujoco", "dm_control", "rerun", "cv2", "matplotlib", "playwright")

PURE = ["credit", "modules.constants", "modules.frames", "modules.errors", "modules.sarsa",
        "modules.arbitration", "modules.activation", "modules.discretize", "modules.agent",
        "modules.perception", "scenes.layout", "scenes.gridworld", "tools.experiments.gridworld",
        "modules.irl", "modules.irl.model", "modules.irl.dp", "tools.experiments.irl_world",
        "modules.irl.likelihood", "modules.irl.fit", "tools.experiments.irl",
        "tools.experiments.trajectories", "tools.experiments.gridworld_jit", "scenes.spec",
        "tools.experiments.io", "tools.experiments.gl",
        "scenes.kinematic", "scenes.task_config", "avatar.kinematics", "modules.agent_batch",
        "modules.perception.batch"]


def _loaded_after(code: str) -> list[str]:
    probe = (f"import sys; {code}; "
             f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return [m for m in out.stdout.strip().split(",") if m]


@pytest.mark.parametrize("module", PURE)
def test_numeric_core_imports_no_simulator_or_viewer(module):
    assert _loaded_after(f"import {module}") == [], f"{module} pulls in a heavy package"


def test_vision_uses_opencv_but_not_mujoco():
    assert _loaded_after("import modules.vision") == ["cv2"]


@pytest.mark.parametrize("argv", [["--help"], ["train", "--help"], ["bench", "train", "--help"],
                                  ["replay", "--help"], ["irl", "--help"],
                                  ["irl", "synth", "--help"]])
def test_help_loads_no_simulator_viewer_or_plotting(argv):
    code = ("import contextlib, io; from tools.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    try: main({argv!r})\n"
            f"    except SystemExit: pass")
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys\n"
                          f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))"],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "", f"walter {' '.join(argv)} imports {out.stdout.strip()}"


def _imports(path: pathlib.Path) -> set[str]:
    """Top-level package names imported anywhere in a file (also inside functions)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def _sources():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob("*.py"))


@pytest.mark.parametrize("package, home", [("rerun", "tools/recording"),
                                           ("matplotlib", "tools/figures"),
                                           ("argparse", "tools/cli")])
def test_one_home_per_dependency(package, home):
    """rerun only in tools/recording, matplotlib only in tools/figures, argument parsing only
    in tools/cli (benchmarks register their own options: tools/bench is their CLI; a sweep
    types its spec values from the config fields, without argparse)."""
    homes = (home, "tools/bench") if package == "argparse" else (home,)
    bad = [str(p.relative_to(ROOT)) for p in _sources()
           if package in _imports(p) and not str(p.relative_to(ROOT)).startswith(homes)]
    assert bad == [], f"{package} imported outside {homes}: {bad}"


def test_only_the_cli_and_benchmarks_print():
    """The experiment library, recording and figures are silent (they return and write)."""
    bad = []
    for p in _sources():
        rel = str(p.relative_to(ROOT))
        if rel.startswith(("tools/cli", "tools/bench")):
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "print":
                bad.append(f"{rel}:{node.lineno}")
    assert bad == [], f"print() outside tools/cli and tools/bench: {bad}"


def test_modules_irl_imports_no_world():
    """modules/irl is a pure core (DESIGN.md: modules/ imports numpy, filterpy, cv2): it
    turns sampled transitions into models; the world that samples them lives in tools/
    (tools.experiments.irl_world)."""
    bad = {str(p.relative_to(ROOT)): sorted(_imports(p) & {"scenes", "avatar", "tools"})
           for p in sorted((ROOT / "modules" / "irl").rglob("*.py"))}
    assert {k: v for k, v in bad.items() if v} == {}
