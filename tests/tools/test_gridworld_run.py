"""The grid-world runner and ``walter gridworld`` end to end (small runs)."""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from tools.experiments.gridworld import GridRunConfig, run_batch


def walter(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tools", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_same_seed_same_curves_whatever_the_batch(engine):
    cfg = GridRunConfig(episodes=6, seeds=(0, 1), eval_points=3, learners=("beta=0.1", "variance", "oracle"),
                        engine=engine)
    alone = run_batch(cfg, [("variance", 1)])
    together = run_batch(cfg, [("beta=0.1", 0), ("variance", 1), ("oracle", 0)])
    again = run_batch(cfg, [("variance", 1)])
    for key in ("reward_per_step", "rms_reward_error", "rms_value_error", "rms_value_error_optimal"):
        np.testing.assert_array_equal(alone[("variance", 1)][key], together[("variance", 1)][key])
        np.testing.assert_array_equal(alone[("variance", 1)][key], again[("variance", 1)][key])
    other = run_batch(GridRunConfig(episodes=6, seed=5, eval_points=3, learners=("variance",), engine=engine),
                      [("variance", 1)])
    assert not np.array_equal(other[("variance", 1)]["reward_per_step"], alone[("variance", 1)]["reward_per_step"])


@pytest.mark.slow
def test_estimates_track_the_configured_rewards():
    """Doubling the food reward doubles the learned food estimates on paid pairs and
    leaves the predator's alone; tripling the predator reward raises the predator's."""
    def estimates(food, pred):
        cfg = GridRunConfig(episodes=500, seeds=(0,), eval_points=2, learners=("variance",),
                            food_reward=food, predator_reward=pred)
        return run_batch(cfg, [("variance", 0)])[("variance", 0)]["mean_estimate_on_paid"]
    base, food2, pred3 = estimates(1.0, 0.5), estimates(2.0, 0.5), estimates(1.0, 1.5)
    assert 1.6 < food2["food"] / base["food"] < 2.4
    assert abs(food2["predator"] / base["predator"] - 1) < 0.25
    assert pred3["predator"] / base["predator"] > 2.0
    assert base["food"] > base["predator"] and pred3["predator"] > base["predator"]


def test_cli_writes_metrics_figure_and_recording(tmp_path):
    out = tmp_path / "gw"
    res = walter("gridworld", "--episodes", "20", "--seeds", "3,8", "--learners", "beta=0.1,naive,oracle",
                 "--eval-points", "4", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert f"walter replay {out}" in res.stdout.splitlines()[-1]   # what to run next
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["final"]) == {"beta=0.1", "naive", "oracle"}
    for block in ("final", "early"):
        entry = metrics[block]["beta=0.1"]["rms_reward_error"]
        assert set(entry) == {"mean", "ci95"} and np.isfinite(entry["mean"])
    assert len(metrics["curves"]["oracle"]["reward_per_step"]) == 2
    assert len(metrics["curves"]["oracle"]["reward_per_step"][0]) == 20
    assert (out / "fig6.png").stat().st_size > 10_000
    from tools.recording.read import read_rrd
    rec = read_rrd(out / "run.rrd")
    paths = rec.entity_paths()
    assert any(p.endswith("gridworld/naive/rms_reward_error") for p in paths)
    x, y = rec.scalars("gridworld/oracle/reward_per_step", timeline="episode")
    assert len(x) == 20
    np.testing.assert_allclose(y, np.mean(metrics["curves"]["oracle"]["reward_per_step"], axis=0))


def test_beta_half_is_flagged(tmp_path):
    res = walter("gridworld", "--episodes", "3", "--seeds", "1", "--learners", "beta=0.5",
                 "--eval-points", "2", "--out", str(tmp_path / "o"))
    assert res.returncode == 0, res.stderr
    assert "beta=0.5" in res.stderr and "(k - 1) * beta" in res.stderr
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["converges"]["beta=0.5"] is False


@pytest.mark.parametrize("args, needle", [
    (["--learners", "beta=0.1,magic"], "magic"),
    (["--learners", "beta=0"], "beta=0"),
    (["--learners", "beta=-0.2"], "beta=-0.2"),
    (["--episodes", "0"], "episodes"),
    (["--episodes", "-3"], "episodes"),
    (["--seeds", "0,0"], "seeds"),
    (["--seeds", "-1"], "seeds"),
    (["--seeds", "two"], "seeds"),
    (["--engine", "gpu"], "engine"),
    (["--q-init", "nan"], "q_init"),
    (["--reward-noise", "-1"], "reward_noise"),
    (["--episodes", "ten"], "episodes"),
    (["--bogus-option", "1"], "bogus"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, args, needle):
    out = tmp_path / "never"
    res = walter("gridworld", *args, "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists()


def test_unwritable_out_is_one_line_exit_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = walter("gridworld", "--episodes", "2", "--out", str(blocker / "sub"))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "--out" in res.stderr
    if os.geteuid() != 0:   # root ignores directory permissions
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        res = walter("gridworld", "--episodes", "2", "--out", str(ro))
        assert res.returncode == 2 and not any(ro.iterdir())


def test_seeds_are_a_list_as_in_eval_gaze(tmp_path):
    """``--seeds 3,8`` runs seeds 3 and 8 (not a count); the default 0..4 keeps the
    seeding of the former ``--seeds 5``: SeedSequence([seed, s, crc32(learner)])."""
    assert GridRunConfig().seeds == (0, 1, 2, 3, 4)
    out = tmp_path / "gw"
    res = walter("gridworld", "--episodes", "4", "--seeds", "3,8", "--learners", "oracle",
                 "--eval-points", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["config"]["seeds"] == [3, 8]
    cfg = GridRunConfig(episodes=4, seeds=(3, 8), learners=("oracle",), eval_points=2)
    alone = run_batch(cfg, [("oracle", 8)])[("oracle", 8)]
    np.testing.assert_array_equal(metrics["curves"]["oracle"]["reward_per_step"][1], alone["reward_per_step"])


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_ends_the_run_and_leaves_no_process(tmp_path, sig):
    proc = subprocess.Popen([sys.executable, "-m", "tools", "gridworld", "--episodes", "100000000",
                             "--learners", "beta=0.1,oracle", "--seeds", "0,1", "--out", str(tmp_path / "o")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    err = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 180
        while not re.search(r"\dk/", "".join(err)) and time.monotonic() < deadline:
            time.sleep(0.2)                # until the threads have played 1000 episodes
        proc.send_signal(sig)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:        # never leave it running, even when the test fails
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    reader.join(timeout=10)
    err = "".join(err)
    assert proc.returncode == 130, err          # SIGTERM is handled like Ctrl-C
    with pytest.raises(ProcessLookupError):       # nothing left in the run's process group
        os.killpg(proc.pid, 0)
    assert not (tmp_path / "o" / "metrics.json").exists()
    assert not [p for p in (tmp_path / "o").iterdir() if p.name.startswith(".") and p.name != ".walter.lock"]
