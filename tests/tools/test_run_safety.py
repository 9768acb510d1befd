"""Never lose a run (issue 12): kill -9 mid-episode and mid-resume, two writers at once,
Ctrl-C, MUJOCO_GL, strict JSON, unique compare keys.

Recordings are read back with ``tools.recording.read`` and tables compared with an
uninterrupted run of the same config.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tools.cli.main import main
from tools.experiments import io as wio
from tools.experiments.train import TrainConfig, train
from tools.recording.read import read_rrd

ROOT = Path(__file__).resolve().parents[2]
CFG = dict(scene="small", perception="privileged", episode_steps=60, record_every=1,
           checkpoint_every=2, seed=3)
ARGS = ["--perception", "privileged", "--scene", "small", "--episode-steps", "60",
        "--record-every", "1", "--checkpoint-every", "2", "--seed", "3"]


def _walter(*args, env=None, capture: bool = False) -> subprocess.Popen:
    """``walter ARGS`` in a subprocess (output discarded unless ``capture``: a long run's
    progress bar would fill an unread pipe)."""
    pipe = subprocess.PIPE if capture else subprocess.DEVNULL
    return subprocess.Popen([sys.executable, "-m", "tools", *map(str, args)], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
                            stdout=pipe, stderr=pipe, text=True)


def _wait_for(predicate, what: str, proc=None, timeout_s: float = 300.0):
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        if predicate():
            return
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"process ended before {what} (status {proc.returncode})")
        time.sleep(0.005)
    raise AssertionError(f"timed out waiting for {what}")


def _open_episodes(run: Path) -> list[int]:
    """Episodes whose episode file is being written (temp file in run/.recording)."""
    return [int(p.name.split("-")[1][:6]) for p in (run / ".recording").glob(".episode-*.tmp")]


def _tables(run: Path) -> dict:
    with np.load(run / "checkpoint.npz") as d:
        return {k: np.array(d[k]) for k in d.files if k != "meta"}


def _summary(run: Path) -> dict:
    s = json.loads((run / "summary.json").read_text())
    s.pop("elapsed_s_this_invocation")
    return s


def _temp_files(run: Path) -> list[str]:
    return [str(p.relative_to(run)) for p in run.rglob("*.tmp")]


def _assert_same_run(run: Path, ref: Path) -> None:
    """Tables and recording of ``run`` equal those of the uninterrupted ``ref``."""
    a, b = _tables(ref), _tables(run)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    s, r = _summary(run), _summary(ref)
    assert s["episodes"] == r["episodes"] and s["reward_estimates"] == r["reward_estimates"]
    assert s["complete"]
    got, want = read_rrd(run / "run.rrd"), read_rrd(ref / "run.rrd")
    assert got.entity_paths() == want.entity_paths()
    for path in want.entity_paths():
        assert got.row_counts(path) == want.row_counts(path), path
    for path, timeline in (("/reward/G", "step"), ("/action/index", "step"),
                           ("/episode/return_G", "episode")):
        (t1, v1), (t2, v2) = got.scalars(path, timeline), want.scalars(path, timeline)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(v1, v2)
    assert not _temp_files(run) and not (run / ".recording").exists()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted 6-episode run."""
    out = tmp_path_factory.mktemp("ref") / "run"
    train(TrainConfig(episodes=6, **CFG), out, show_progress=False)
    return out


@pytest.mark.slow
def test_kill_9_mid_episode_then_resume_loses_nothing(reference, tmp_path):
    run = tmp_path / "run"
    proc = _walter("train", *ARGS, "--episodes", "6", "--out", run)
    _wait_for(lambda: any(e >= 3 for e in _open_episodes(run)), "episode 3", proc)
    proc.kill()                                   # SIGKILL: no handler, no cleanup
    proc.wait()
    assert _temp_files(run), "killed between episodes, not mid-episode"
    assert not (run / "run.rrd").exists()         # the first invocation never closed
    # the checkpoint holds episodes 0-1 or 0-3 (every 2); later episode files are replayed
    train(None, run, resume=True, show_progress=False)
    _assert_same_run(run, reference)
    rec = read_rrd(run / "run.rrd")
    assert rec.row_counts("/reward/G")["step"] == 6 * 60   # no partial steps of episode 3


@pytest.mark.slow
def test_kill_9_during_resume_of_a_finished_run_keeps_its_recording(reference, tmp_path):
    run = tmp_path / "run"
    train(TrainConfig(episodes=3, **CFG), run, show_progress=False)
    before = {name: (run / name).read_bytes() for name in ("run.rrd", "summary.json")}
    proc = _walter("train", "--resume", run, "--episodes", "6")
    _wait_for(lambda: any(e >= 4 for e in _open_episodes(run)), "episode 4", proc)
    proc.kill()
    proc.wait()
    for name, data in before.items():             # the complete recording is intact
        assert (run / name).read_bytes() == data, name
    assert len(read_rrd(run / "run.rrd").scalars("/episode/return_G", "episode")[0]) == 3
    train(TrainConfig(episodes=6), run, resume=True, show_progress=False)
    _assert_same_run(run, reference)


def test_ctrl_c_mid_episode_keeps_only_complete_episodes(tmp_path):
    run = tmp_path / "run"

    def stop(episode, t):
        if episode == 2 and t == 17:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        train(TrainConfig(episodes=4, **CFG), run, show_progress=False, on_step=stop)
    rec = read_rrd(run / "run.rrd")
    t, _ = rec.scalars("/reward/G", "step")
    np.testing.assert_array_equal(t, np.arange(2 * 60))   # episodes 0 and 1, not 2's 17 steps
    assert len(rec.scalars("/episode/return_G", "episode")[0]) == 2
    assert not _temp_files(run) and not (run / ".recording").exists()
    assert json.loads((run / "summary.json").read_text())["episodes_done"] == 2


def test_second_writer_fails_at_once_and_the_first_is_unharmed(tmp_path, capsys):
    run = tmp_path / "run"
    proc = _walter("train", *ARGS, "--episodes", "500", "--out", run)
    try:
        _wait_for(lambda: _open_episodes(run), "the first episode", proc)   # SIGTERM handled
        assert (run / wio.LOCK_NAME).read_text().strip() == str(proc.pid)
        config = (run / "config.json").read_text()
        for argv in (["train", *ARGS, "--seed", "9", "--force", "--out", str(run)],
                     ["train", "--resume", str(run)],
                     ["gridworld", "--episodes", "2", "--force", "--out", str(run)]):
            assert main(argv) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and "in use by another walter run" in err[0], err
            assert f"pid {proc.pid}" in err[0]
        assert (run / "config.json").read_text() == config
        proc.send_signal(signal.SIGTERM)          # the first writer ends cleanly
        assert proc.wait(timeout=120) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
    done = json.loads((run / "summary.json").read_text())["episodes_done"]
    with np.load(run / "checkpoint.npz") as d:        # one run's state, resumable
        meta = json.loads(str(d["meta"]))
    # SIGTERM between two episodes leaves the checkpoint of the last checkpoint_every
    assert done - 2 <= meta["next_episode"] <= done and meta["config"]["seed"] == 3
    assert len(read_rrd(run / "run.rrd").scalars("/episode/return_G", "episode")[0]) == done
    wio.open_run_dir(run, resume=True).close()        # the lock went with the process


def test_two_fresh_writers_at_once_one_wins_the_folder_stays_whole(tmp_path):
    run = tmp_path / "run"
    procs = [_walter("train", *ARGS, "--episodes", "2", "--episode-steps", "10", "--seed",
                     str(s), "--out", run, capture=True) for s in (1, 2)]
    results = [(p.wait(timeout=600), p.communicate()[1]) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    loser = next(err for code, err in results if code == 2).strip().splitlines()
    assert len(loser) == 1 and ("in use" in loser[0] or "not empty" in loser[0]), loser
    winner_seed = json.loads((run / "config.json").read_text())["seed"]
    with np.load(run / "checkpoint.npz") as d:     # config and checkpoint of the same run
        assert json.loads(str(d["meta"]))["config"]["seed"] == winner_seed
    assert _summary(run)["config"]["seed"] == winner_seed


def test_force_replaces_a_run_and_a_failing_force_changes_nothing(reference, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(reference, run)
    (run / ".recording").mkdir()
    (run / ".recording" / "episode-000007.rrd").write_bytes(b"stale")
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    bad = ["train", *ARGS, "--episodes", "1", "--force", "--scene", "nosuchpreset", "--out",
           str(run)]
    assert main(bad) == 2 and "nosuchpreset" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before
    assert main(["train", *ARGS, "--episodes", "1", "--episode-steps", "10", "--seed", "8",
                 "--force", "--out", str(run)]) == 0
    assert _summary(run)["config"]["seed"] == 8 and _summary(run)["episodes_done"] == 1
    assert not (run / ".recording").exists()
    assert len(read_rrd(run / "run.rrd").scalars("/episode/return_G", "episode")[0]) == 1


def test_open_run_dir_removes_stale_temp_files_and_keeps_the_lock_until_closed(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / ".summary.json.abc.tmp").write_text("half")
    (run / "keep.txt").write_text("mine")
    with wio.open_run_dir(run, resume=True) as held:
        assert sorted(p.name for p in run.iterdir()) == [wio.LOCK_NAME, "keep.txt"]
        assert (run / wio.LOCK_NAME).read_text().strip() == str(os.getpid())
        with pytest.raises(ValueError, match="in use"):
            wio.open_run_dir(run, resume=True)
    assert held._fd is None
    wio.open_run_dir(run, resume=True).close()    # free again once closed


def test_mujoco_gl_one_line_for_rendering_commands_ignored_by_the_others(tmp_path):
    """MUJOCO_GL=bogus does not matter to commands that never render; a backend that
    cannot render is one line naming it and egl, with nothing written."""
    cases = {}
    for name, gl in (("bogus", "bogus"), ("osmesa", "osmesa"), ("glfw", "glfw"), ("empty", "")):
        cases[f"build-{name}"] = (gl, ["scene", "build", "small", "--out", tmp_path / name], 2)
    cases["train-rendered-osmesa"] = ("osmesa", ["train", "--perception", "rendered", "--out",
                                                 tmp_path / "tr"], 2)
    cases["train-privileged-bogus"] = ("bogus", ["train", "--perception", "privileged",
                                                 "--scene", "small", "--episodes", "1",
                                                 "--episode-steps", "5", "--out",
                                                 tmp_path / "tp"], 0)
    cases["gridworld-bogus"] = ("bogus", ["gridworld", "--episodes", "2", "--seeds", "1",
                                          "--learners", "oracle", "--workers", "1",
                                          "--eval-points", "2", "--out", tmp_path / "gw"], 0)
    cases["presets-bogus"] = ("bogus", ["scene", "presets"], 0)
    procs = {k: (_walter(*argv, env={"MUJOCO_GL": gl}, capture=True), gl, argv, code)
             for k, (gl, argv, code) in cases.items()}
    for key, (proc, gl, argv, code) in procs.items():
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == code, (key, err)
        if code == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and f"MUJOCO_GL={gl!r}" in lines[0], (key, err)
            assert "MUJOCO_GL=egl" in lines[0]
            assert not Path(argv[-1]).exists(), key
        else:
            assert "Traceback" not in err, (key, err)


def test_json_outputs_are_strict(reference, tmp_path, capsys):
    def strict(path):
        return json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"{path}: {c}"))
    wio.write_json(tmp_path / "x.json", {"nan": float("nan"), "inf": -np.inf, 1: np.float32(2),
                                         "n": np.int64(3), "a": np.array([1.0, np.nan]),
                                         "t": (True, np.bool_(False))})
    assert strict(tmp_path / "x.json") == {"nan": None, "inf": None, "1": 2.0, "n": 3,
                                           "a": [1.0, None], "t": [True, False]}
    gw = tmp_path / "gw"   # one seed: every 95 % CI is undefined, written as null
    assert main(["gridworld", "--episodes", "3", "--seeds", "1", "--learners", "oracle",
                 "--workers", "1", "--eval-points", "2", "--out", str(gw)]) == 0
    capsys.readouterr()
    metrics = strict(gw / "metrics.json")
    assert metrics["final"]["oracle"]["reward_per_step"]["ci95"] is None
    for name in ("config.json", "summary.json"):
        strict(reference / name)


def test_compare_keys_runs_with_the_same_name_apart(tmp_path, capsys):
    from tools.experiments.compare import unique_labels
    for parent, litter in (("x", 1), ("y", 5)):
        folder = tmp_path / parent / "train"
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(json.dumps({
            "config": {"policy": "random", "learner": "oracle", "perception": "truth"},
            "reward_estimates": {}, "episodes": [
                {"episode": 0, "active": ["litter"], "litter_collected": litter}]}))
    x, y = tmp_path / "x" / "train", tmp_path / "y" / "train"
    assert main(["compare", str(x), str(y), "--out", str(tmp_path / "cmp")]) == 0
    capsys.readouterr()
    saved = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert set(saved) == {"x/train", "y/train"}
    assert saved["x/train"]["groups"]["random"]["litter_collected"]["mean"] == 1.0
    assert saved["y/train"]["groups"]["random"]["litter_collected"]["mean"] == 5.0
    assert unique_labels([tmp_path / "a" / "b" / "r", tmp_path / "c" / "b" / "r",
                          tmp_path / "q"]) == ["a/b/r", "c/b/r", "q"]
