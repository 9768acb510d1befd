"""walter train --trajectories: the steps of the run as a walter irl input, whole episodes
only, the same after an interrupt and resume."""
import numpy as np
import pyarrow.parquet as pq
import pytest

from modules.constants import MODULES
from tools.experiments.train import TrainConfig, train
from tools.experiments.trajectories import read_trajectories

SHORT = dict(scene="small", episode_steps=20, perception="truth", checkpoint_every=1,
             record_every=0, seed=5, episodes=2, trajectories=True)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("traj")
    summary = train(TrainConfig(**SHORT), out, show_progress=False)
    return out, summary


def test_trajectories_hold_every_step_with_the_runs_active_modules(full_run):
    out, summary = full_run
    traj = read_trajectories(out)
    table = pq.read_table(out / "trajectories.parquet").to_pydict()
    assert len(table["episode"]) == 2 * 20 and table["step"][:20] == list(range(20))
    for row in summary["episodes"]:
        e = row["episode"]
        on = {m for m in MODULES if table[f"active_{m}"][e * 20]}
        assert on == set(row["active"])
        assert all(table[f"state_{m}"][e * 20] is None for m in set(MODULES) - on)
        g = sum(sum(table[f"reward_{m}"][e * 20:(e + 1) * 20]) for m in row["active"])
        assert g == pytest.approx(row["return_G"])
    assert traj.meta["source"] == "train" and traj.meta["configured"]["weights"]["litter"] == 4.0
    assert (traj.steps.states < 441).all() and set(np.unique(traj.steps.actions)) <= set(range(5))


def test_interrupted_then_resumed_writes_the_same_file(full_run, tmp_path):
    def stop(episode, t):
        if episode == 1 and t == 7:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        train(TrainConfig(**SHORT), tmp_path, show_progress=False, on_step=stop)
    assert sorted(set(pq.read_table(tmp_path / "trajectories.parquet")["episode"].to_pylist())) == [0]
    train(None, tmp_path, resume=True, show_progress=False)
    assert pq.read_table(tmp_path / "trajectories.parquet").equals(
        pq.read_table(full_run[0] / "trajectories.parquet"))


def test_walter_irl_reads_the_run_folder_and_compares_with_the_configured_rewards(full_run, tmp_path):
    import json

    from tools.cli.main import main

    out = tmp_path / "fit"
    assert main(["irl", str(full_run[0]), "--out", str(out), "--bootstrap", "2", "--surface-points",
                 "0", "--model-layouts", "2", "--model-poses-per-layout", "200"]) == 0
    result = json.loads((out / "irl.json").read_text())
    assert result["n_steps"] == 40 and "truth" not in result
    fitted = result["modules"]
    assert set(result["errors_vs_configured"]) == set(fitted)
    conf = result["configured"]["estimates"]
    raw = {"litter": 4.0, "obstacle": 1.0, "walkway": 0.8}
    assert sum(conf[m]["weight"] for m in fitted) == pytest.approx(len(fitted))
    for pair, r in result["ratios"].items():
        a, b = pair.split("/")
        assert r["configured"] == pytest.approx(raw[a] / raw[b])


def test_the_mujoco_reference_world_writes_the_same_trajectories(full_run, tmp_path, monkeypatch):
    """--trajectories on the MuJoCo path (the reference world, scalar perception) and on the
    kinematic path (the default for truth/privileged) write the same file and summary."""
    import functools
    import json

    from tools.experiments import train as train_mod

    monkeypatch.setattr(train_mod, "EpisodeRunner", functools.partial(
        train_mod.EpisodeRunner, world="mujoco", perception="scalar"))
    train(TrainConfig(**SHORT), tmp_path, show_progress=False)
    assert pq.read_table(tmp_path / "trajectories.parquet").equals(
        pq.read_table(full_run[0] / "trajectories.parquet"))
    ref, fast = (json.loads((out / "summary.json").read_text()) for out in (tmp_path, full_run[0]))
    for s in (ref, fast):
        s.pop("elapsed_s_this_invocation")
    assert ref == fast
