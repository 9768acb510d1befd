"""walter train: outputs, determinism, resume, checkpoint errors, --rewards errors."""
import json

import numpy as np
import pytest

from tools import cli
from tools.experiments.train import TrainConfig, train

SHORT = dict(scene="small", episode_steps=30, perception="privileged", checkpoint_every=1,
             record_every=2, seed=3)


def _cfg(**kw):
    return TrainConfig(**{**SHORT, "episodes": 4, **kw})


def _tables(out):
    with np.load(out / "checkpoint.npz") as d:
        return {k: np.array(d[k]) for k in d.files if k != "meta"}


def _summary(out):
    s = json.loads((out / "summary.json").read_text())
    s.pop("elapsed_s_this_invocation")
    return s


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    train(_cfg(), out, show_progress=False)
    return out


def test_outputs_exist_and_summary_has_rows_and_estimates(full_run):
    names = {p.name for p in full_run.iterdir()}
    assert {"config.json", "summary.json", "checkpoint.npz", "run.rrd", "fig8.png",
            "fig9.png", "learning.png"} <= names
    s = _summary(full_run)
    assert len(s["episodes"]) == 4 and s["complete"]
    row = s["episodes"][0]
    for key in ("active", "return_G", "litter_collected", "obstacle_hit_steps",
                "on_walkway_fraction", "distance_walked_m", "fixation_shares"):
        assert key in row
    assert 2 <= len(row["active"]) <= 3
    assert row["distance_walked_m"] == pytest.approx(30 * 1.3 * 0.3, rel=1e-6)
    # foveal beliefs: the walker sometimes acts on a wrong state of an active module
    errors = [e["state_error_shares"] for e in s["episodes"]]
    assert all(set(err) == set(e["active"]) for err, e in zip(errors, s["episodes"]))
    assert all(0 <= v <= 1 for err in errors for v in err.values())
    assert max(v for err in errors for v in err.values()) > 0
    for m in ("litter", "obstacle", "walkway"):
        block = s["reward_estimates"][m]
        assert {"normalised_rms_error", "mean_estimate_on_paid", "configured_reward",
                "normalised_rms_error_first_checkpoint"} <= set(block)
    assert s["reward_estimates"]["litter"]["configured_reward"] == 4.0
    from tools.recording.read import read_rrd
    rec = read_rrd(full_run / "run.rrd")
    paths = rec.entity_paths()
    assert any(p.startswith("/episode/") for p in paths)


def test_truth_perception_never_acts_on_a_wrong_state(tmp_path):
    s = train(_cfg(perception="truth", episodes=2), tmp_path, show_progress=False)
    for e in s["episodes"]:
        assert e["state_error_shares"] == {m: 0.0 for m in e["active"]}
        assert e["state_bins_off"] == {m: 0.0 for m in e["active"]}


def test_same_seed_gives_identical_summary(full_run, tmp_path):
    train(_cfg(), tmp_path, show_progress=False)
    assert _summary(tmp_path) == _summary(full_run)
    other = tmp_path / "other"
    train(_cfg(seed=4), other, show_progress=False)
    assert _summary(other)["episodes"] != _summary(full_run)["episodes"]


def test_interrupted_then_resumed_equals_uninterrupted(full_run, tmp_path):
    def stop(episode, t):
        if episode == 2 and t == 11:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        train(_cfg(), tmp_path, show_progress=False, on_step=stop)
    assert json.loads((tmp_path / "summary.json").read_text())["episodes_done"] == 2
    assert (tmp_path / "run.rrd").is_file()
    train(None, tmp_path, resume=True, show_progress=False)
    a, b = _tables(full_run), _tables(tmp_path)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    resumed, full = _summary(tmp_path), _summary(full_run)
    assert resumed["episodes"] == full["episodes"]
    assert resumed["reward_estimates"] == full["reward_estimates"]


def test_eq11_training_prices_learned_pairs_and_old_runs_resume_raw(tmp_path):
    # 4 short episodes: hardly a pair is tried 20 times, so priced Eq. 11 sees flat rows
    # (all losses 0, ties broken at random) where the raw tables' draws decide the looks
    shares = {}
    for k in (0, 20):
        s = train(_cfg(gaze="uncertainty", min_visits=k), tmp_path / f"k{k}", show_progress=False)
        shares[k] = [e["fixation_shares"] for e in s["episodes"]]
        assert s["config"]["min_visits"] == k
    assert shares[0] != shares[20]
    # the gaze horizon reaches the trackers: the beliefs Eq. 11 prices are wider
    s = train(_cfg(gaze="uncertainty", min_visits=0, gaze_horizon=4), tmp_path / "h4",
              show_progress=False)
    assert s["config"]["gaze_horizon"] == 4
    assert [e["fixation_shares"] for e in s["episodes"]] != shares[0]
    # a run written before the options existed (no min_visits, no gaze_horizon anywhere)
    # resumes with 0 and 1
    run = tmp_path / "k0"
    cfg = json.loads((run / "config.json").read_text())
    del cfg["min_visits"], cfg["gaze_horizon"]
    (run / "config.json").write_text(json.dumps(cfg))
    with np.load(run / "checkpoint.npz") as d:
        arrays = {k: np.array(d[k]) for k in d.files}
    meta = json.loads(str(arrays["meta"]))
    del meta["config"]["min_visits"], meta["config"]["gaze_horizon"]
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(run / "checkpoint.npz", **arrays)
    s = train(_cfg(gaze="uncertainty", episodes=5), run, resume=True, show_progress=False)
    assert s["episodes_done"] == 5 and s["config"]["min_visits"] == 0
    assert s["config"]["gaze_horizon"] == 1


def test_negative_min_visits_is_a_one_line_error(tmp_path, capsys):
    out = tmp_path / "out"
    err = _one_line_error(capsys, ["train", "--min-visits", "-1", "--out", str(out)])
    assert "min_visits=-1" in err and not out.exists()


def _one_line_error(capsys, argv):
    status = cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert status == 2 and "\n" not in err and "error" in err
    return err


def test_corrupt_or_mismatched_checkpoint_is_a_one_line_error(full_run, tmp_path, capsys):
    import shutil
    run = tmp_path / "run"
    shutil.copytree(full_run, run)
    (run / "checkpoint.npz").write_bytes(b"not a zip file")
    assert "corrupt" in _one_line_error(capsys, ["train", "--resume", str(run)])
    shutil.copy(full_run / "checkpoint.npz", run / "checkpoint.npz")
    cfg = json.loads((run / "config.json").read_text())
    cfg["rewards"] = "litter=1"
    (run / "config.json").write_text(json.dumps(cfg))
    assert "another run" in _one_line_error(capsys, ["train", "--resume", str(run)])
    assert "only --episodes" in _one_line_error(
        capsys, ["train", "--resume", str(run), "--seed", "5"])


@pytest.mark.parametrize("text", ["litter=x", "food=1", "litter", "litter=1,litter=2",
                                  "walkway=inf"])
def test_bad_rewards_one_line_error_nothing_written(tmp_path, capsys, text):
    out = tmp_path / "out"
    err = _one_line_error(capsys, ["train", "--rewards", text, "--out", str(out)])
    assert "rewards" in err
    assert not out.exists()


@pytest.mark.slow
def test_other_reward_values_are_learned(tmp_path):
    """litter 1, obstacle 2, walkway 0.3 on a short privileged run (120 episodes x 100 steps,
    variance-weighted credit, Eq. 18, the fastest rule): the world pays exactly these
    values, and from the global reward alone every module's error falls, the estimates
    take the configured order (obstacle > litter > walkway, unlike the defaults' litter >
    obstacle > walkway), and the litter and obstacle estimates close at least half of
    their initial gap to the configured value. (The walkway split converges slowest: it
    is paid on nearly the same steps as the obstacle module.) Noiseless truth states over
    the full circle (field 180): with issue 13's defaults — the paper's 50 deg field,
    foveal privileged perception — 120 short episodes no longer suffice for litter
    (error 0.50 vs 0.46 initial on truth states, 0.52 privileged)."""
    from modules.agent import mean_estimate_on_paid
    rewards = {"litter": 1.0, "obstacle": 2.0, "walkway": 0.3}
    s = train(TrainConfig(episodes=120, episode_steps=100, perception="truth", seed=1,
                          object_field_deg=180.0,
                          learner="variance", record_every=0, checkpoint_every=1000,
                          rewards="litter=1,obstacle=2,walkway=0.3"),
              tmp_path, show_progress=False)
    t = _tables(tmp_path)
    est = s["reward_estimates"]
    for i, m in enumerate(("litter", "obstacle", "walkway")):
        assert est[m]["configured_reward"] == rewards[m]
        paid = t["paid"][i] > 0
        assert paid.any()   # every payment is exactly the configured value
        np.testing.assert_allclose(t["true_sum"][i][paid] / t["paid"][i][paid], rewards[m])
        assert est[m]["normalised_rms_error"] < 0.8 * est[m]["normalised_rms_error_initial"], m
    mean = {m: est[m]["mean_estimate_on_paid"] for m in rewards}
    assert mean["obstacle"] > mean["litter"] > mean["walkway"], mean
    for i, m in ((0, "litter"), (1, "obstacle")):
        start = mean_estimate_on_paid(t["r_hat_init"][i], t["visits"][i], t["paid"][i])
        assert abs(mean[m] - rewards[m]) < 0.5 * abs(start - rewards[m]), (m, start, mean[m])


@pytest.mark.render
def test_short_rendered_run_end_to_end(tmp_path):
    s = train(TrainConfig(**{**SHORT, "perception": "rendered", "episodes": 2,
                             "episode_steps": 12, "record_every": 1, "image_every": 3}),
              tmp_path, show_progress=False)
    assert s["episodes_done"] == 2
    shares = s["episodes"][0]["fixation_shares"]
    assert set(shares) <= {"litter", "obstacle", "walkway"} and abs(sum(shares.values()) - 1) < 1e-9
    from tools.recording.read import read_rrd
    assert (tmp_path / "fig8.png").stat().st_size > 10_000
    read_rrd(tmp_path / "run.rrd")


@pytest.mark.parametrize("value", ["0", "200"])
def test_object_field_out_of_range_one_line_error(tmp_path, capsys, value):
    out = tmp_path / "out"
    err = _one_line_error(capsys, ["train", "--object-field-deg", value, "--out", str(out)])
    assert "object_field_deg" in err and "(0, 180]" in err
    assert not out.exists()
