"""walter sweep on Ray: a tiny local sweep, kill + --resume, a failing cell, a real cluster.

Every process a test starts carries ``WALTER_SWEEP_TEST=<token>`` in its environment; the
test ends exactly those (by PID, found in /proc/*/environ), never Ray processes by name.
"""
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from tools.experiments import compare
from tools.experiments.sweep import run_sweep
from tools.experiments.sweep_spec import load_sweep

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
SPEC = """\
command = "train"
[base]
perception = "truth"
episodes = 6
episode_steps = 40
record_every = 0
checkpoint_every = 1
[grid]
seed = [0, 1]
learner = ["beta=0.1", "oracle"]
"""


# -- processes ------------------------------------------------------------------------------
def _env(token: str) -> dict:
    env = dict(os.environ, WALTER_SWEEP_TEST=token, MUJOCO_GL="egl", RAY_USAGE_STATS_ENABLED="0",
               RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env.pop("RAY_ADDRESS", None)
    return env


def _marked(token: str) -> list[int]:
    """PIDs of live (non-zombie) processes whose environment carries the token."""
    needle = f"WALTER_SWEEP_TEST={token}".encode()
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            if needle in (d / "environ").read_bytes().split(b"\0") and \
                    (d / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


def _wait_gone(token: str, timeout_s: float) -> list[int]:
    end = time.monotonic() + timeout_s
    while (left := _marked(token)) and time.monotonic() < end:
        time.sleep(0.2)
    return left


def _kill_marked(token: str) -> None:
    for pid in _marked(token):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert _wait_gone(token, 20) == []


def _walter(args, token) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tools", "sweep", *map(str, args)], cwd=ROOT,
                            env=_env(token), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


# -- sweep.json -----------------------------------------------------------------------------
def _strict_load(path: Path) -> dict:
    def refuse(x):
        raise ValueError(f"{path}: non-JSON constant {x}")
    return json.loads(path.read_text(), parse_constant=refuse)


def _untimed(obj):
    if isinstance(obj, dict):
        return {k: _untimed(v) for k, v in obj.items() if k != "elapsed_s"}
    if isinstance(obj, list):
        return [_untimed(v) for v in obj]
    return obj


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted tiny sweep (2 seeds x 2 learners), run in-process on local Ray."""
    root = tmp_path_factory.mktemp("sweep_ref")
    (root / "spec.toml").write_text(SPEC)
    sweep = load_sweep(root / "spec.toml")
    seen = []
    result = run_sweep(sweep, root / "out", progress=lambda p: seen.append((p.done, p.running)))
    return root, result, seen


def test_tiny_local_sweep_writes_run_folders_and_groups(reference):
    root, result, seen = reference
    out = root / "out"
    assert result == _strict_load(out / "sweep.json")
    assert result["complete"] and result["counts"]["done"] == 4
    names = [c["name"] for c in result["cells"]]
    assert names == ["seed=0,learner=beta=0.1", "seed=0,learner=oracle",
                     "seed=1,learner=beta=0.1", "seed=1,learner=oracle"]
    assert seen[-1] == (4, 0) and max(r for _, r in seen) == 2   # one task per core
    for cell in result["cells"]:
        folder = out / "cells" / cell["name"]
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["complete"] and summary["config"] == cell["config"]
        for m in ("litter", "obstacle", "walkway"):
            assert cell["metrics"][f"reward_estimates.{m}.normalised_rms_error"] == \
                summary["reward_estimates"][m]["normalised_rms_error"]
        assert {"checkpoint.npz", "run.rrd", "config.json", "fig8.png"} <= \
            {p.name for p in folder.iterdir()}
    # the cell folders are ordinary train runs: walter compare reads them
    table = compare.compare([out / "cells" / n for n in names], window=2)
    assert table[names[1]]["learner"] == "oracle"
    groups = {g["label"]: g for g in result["groups"]}
    assert set(groups) == {"learner=beta=0.1", "learner=oracle"}
    for label, g in groups.items():
        assert g["n"] == 2 and "seed" not in g["config"]
        cells = [c for c in result["cells"] if c["name"] in g["cells"]]
        key = "reward_estimates.walkway.mean_estimate_on_paid"
        values = [c["metrics"][key] for c in cells]
        assert g["metrics"][key]["mean"] == pytest.approx(np.mean(values))
        half = 12.706204736 * np.std(values, ddof=1) / np.sqrt(2)
        assert g["metrics"][key]["ci95"] == pytest.approx(half)
    # oracle credit gives each module its own reward: estimates end at the true values
    assert groups["learner=oracle"]["metrics"]["reward_estimates.walkway.normalised_rms_error"]["mean"] < \
        groups["learner=beta=0.1"]["metrics"]["reward_estimates.walkway.normalised_rms_error"]["mean"]
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_lock_step_seed_cells_give_the_groups_of_one_seed_cells(reference, tmp_path):
    """A train cell with ``seeds`` runs ``walter train --seeds`` (lock-step, one seed-<s>/
    folder each); every run is one sample of its group, so the groups equal those of the
    one-seed-per-cell reference sweep."""
    _, ref, _ = reference
    spec = SPEC.replace("[grid]\nseed = [0, 1]\n", "seeds = \"0,1\"\n[grid]\n")
    (tmp_path / "spec.toml").write_text(spec)
    result = run_sweep(load_sweep(tmp_path / "spec.toml"), tmp_path / "out")
    assert result["counts"]["done"] == 2
    ref_cells = {c["name"]: c for c in ref["cells"]}
    for cell in result["cells"]:
        learner = cell["config"]["learner"]
        assert sorted(p.name for p in (tmp_path / "out" / "cells" / cell["name"]).glob("seed-*")) \
            == ["seed-0", "seed-1"]
        assert cell["samples"] == [ref_cells[f"seed={s},learner={learner}"]["metrics"] for s in (0, 1)]
    groups = {g["label"]: g for g in ref["groups"]}
    for g in result["groups"]:
        assert g["n"] == 2
        assert g["metrics"] == groups[g["label"]]["metrics"]


def _next_episode(ckpt: Path) -> int | None:
    try:
        with np.load(ckpt) as data:
            return json.loads(str(data["meta"]))["next_episode"]
    except (OSError, ValueError, KeyError):
        return None


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_resume_after_the_driver_is_stopped_gives_the_same_sweep(reference, tmp_path, sig):
    _, ref, _ = reference
    (tmp_path / "spec.toml").write_text(SPEC)
    out, token = tmp_path / "out", uuid.uuid4().hex
    proc = _walter([tmp_path / "spec.toml", "--out", out], token)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:   # a train cell mid-run
            if any((_next_episode(c) or 0) < 6 for c in out.glob("cells/*/checkpoint.npz")
                   if not (c.parent / "cell.json").exists()):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=90)
        if sig == signal.SIGINT:   # Ctrl-C: a clean stop, Ray shut down by the driver
            assert proc.returncode == 130, err
            assert _wait_gone(token, 15) == [], "Ray processes left after Ctrl-C"
            partial = _strict_load(out / "sweep.json")
            assert not partial["complete"] and partial["counts"]["interrupted"] >= 1
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        _kill_marked(token)
    unfinished = [d for d in out.glob("cells/*") if not (d / "cell.json").exists()]
    continued = {d.name: (d / "config.json").stat().st_ino for d in unfinished
                 if (d / "checkpoint.npz").exists()}
    assert continued, "no train cell was interrupted after its first checkpoint"
    proc = _walter([tmp_path / "spec.toml", "--out", out, "--resume"], token)
    try:
        _, err = proc.communicate(timeout=180)
    finally:
        _kill_marked(token)
    assert proc.returncode == 0, err
    assert "sweep:" in err and "4/4" in err and "failed=0" in err   # the progress bar
    result = _strict_load(out / "sweep.json")
    assert _untimed(result) == _untimed(ref)
    for name, inode in continued.items():   # continued from the checkpoint, not restarted
        assert (out / "cells" / name / "config.json").stat().st_ino == inode


def test_a_failing_cell_is_reported_and_the_others_finish(reference, tmp_path, capsys):
    from tools.cli.main import main

    root, _, _ = reference
    policy = root / "out" / "cells" / "seed=0,learner=oracle"
    (tmp_path / "s.toml").write_text(f"""\
command = "eval-gaze"
[base]
episodes = 1
seeds = [0]
noise = [1.0]
episode_steps = 10
fixation_frames = 2
[zip]
policy = ["{policy}", "{tmp_path / 'no_such_run'}"]
""")
    code = main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert code == 1
    result = _strict_load(tmp_path / "out" / "sweep.json")
    done, failed = result["cells"]
    assert done["status"] == "done" and failed["status"] == "failed"
    assert "no checkpoint.npz" in failed["error"] and failed["name"] in captured.err
    assert (tmp_path / "out" / "cells" / done["name"] / "gaze.json").is_file()
    assert [g["n"] for g in result["groups"]] == [1]
    assert "results.1.uncertainty.reward_per_step.mean" in result["groups"][0]["metrics"]
    assert "1 cells done, 1 failed" in captured.out
    assert f"walter replay {tmp_path / 'out' / 'cells' / done['name']}  " in captured.out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sweep_on_a_ray_cluster_started_with_ray_start(tmp_path):
    port, token = _free_port(), uuid.uuid4().hex
    temp = Path("/tmp") / f"wsw{token[:8]}"   # short: Ray's socket paths must stay < 108 chars
    head = subprocess.Popen(
        [sys.executable, "-m", "ray.scripts.scripts", "start", "--head", "--block",
         f"--port={port}", "--node-ip-address=127.0.0.1", "--num-cpus=2",
         "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"],
        env=_env(token), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                connect_probe = socket.create_connection(("127.0.0.1", port), timeout=1)
                connect_probe.close()
                break
            except OSError:
                assert head.poll() is None, head.stderr.read()
                time.sleep(0.5)
        (tmp_path / "s.toml").write_text("""\
command = "gridworld"
[base]
episodes = 40
seeds = [0, 1]
workers = 1
eval_points = 2
learners = ["beta=0.1", "oracle"]
[grid]
seed = [0, 1]
""")
        proc = _walter([tmp_path / "s.toml", "--out", tmp_path / "out",
                        "--address", f"127.0.0.1:{port}"], token)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        result = _strict_load(tmp_path / "out" / "sweep.json")
        assert result["counts"]["done"] == 2 and [g["n"] for g in result["groups"]] == [2]
        assert (tmp_path / "out" / "cells" / "seed=1" / "metrics.json").is_file()
        assert head.poll() is None, "the cluster must outlive the driver that connected to it"
    finally:
        _kill_marked(token)
        head.wait(timeout=30)
        shutil.rmtree(temp, ignore_errors=True)

