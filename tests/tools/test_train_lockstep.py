"""walter train --seeds: lock-step runs equal single-seed runs, folder by folder (config,
summary, checkpoint tables, trajectories.parquet); resume."""
import dataclasses
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from tools import cli
from tools.experiments.train import TrainConfig, seed_folder, train, train_seeds

CFG = TrainConfig(scene="small", episode_steps=30, perception="privileged", checkpoint_every=1,
                  record_every=2, episodes=3, rewards="litter=3,obstacle=0.6,walkway=1.2",
                  trajectories=True)
SEEDS = (3, 4, 5)


def _summary(out):
    s = json.loads((out / "summary.json").read_text())
    s.pop("elapsed_s_this_invocation")
    return s


def _tables(out):
    with np.load(out / "checkpoint.npz") as d:
        return {k: np.array(d[k]) for k in d.files}


def _assert_same_run(a, b):
    assert json.loads((a / "config.json").read_text()) == json.loads((b / "config.json").read_text())
    assert _summary(a) == _summary(b)
    ta, tb = _tables(a), _tables(b)
    assert ta.keys() == tb.keys()
    for k in ta:
        assert np.array_equal(ta[k], tb[k]), k
    traj_a, traj_b = pq.read_table(a / "trajectories.parquet"), pq.read_table(b / "trajectories.parquet")
    assert traj_a.num_rows == 3 * 30 and traj_a.equals(traj_b)


@pytest.fixture(scope="module")
def singles(tmp_path_factory):
    root = tmp_path_factory.mktemp("single")
    for s in SEEDS:
        train(dataclasses.replace(CFG, seed=s), root / f"s{s}", show_progress=False)
    return root


def test_lockstep_runs_equal_single_seed_runs(singles, tmp_path):
    out = tmp_path / "lock"
    summaries = train_seeds(CFG, SEEDS, out, show_progress=False)
    assert sorted(summaries) == list(SEEDS)
    for s in SEEDS:
        folder = seed_folder(out, s)
        assert {"config.json", "summary.json", "checkpoint.npz", "run.rrd", "fig8.png"} <= {
            p.name for p in folder.iterdir()}
        _assert_same_run(folder, singles / f"s{s}")
    assert summaries[3]["episodes"] != summaries[4]["episodes"]


def test_interrupted_lockstep_resumes_per_folder(singles, tmp_path):
    def stop(episode, t):
        if episode == 1 and t == 11:
            raise KeyboardInterrupt
    out = tmp_path / "lock"
    with pytest.raises(KeyboardInterrupt):
        train_seeds(CFG, SEEDS, out, show_progress=False, on_step=stop)
    for s in SEEDS:
        assert _summary(seed_folder(out, s))["episodes_done"] == 1
    train(None, seed_folder(out, 4), resume=True, show_progress=False)   # one folder alone
    train_seeds(None, None, out, resume=True, show_progress=False)       # the rest together
    for s in SEEDS:
        _assert_same_run(seed_folder(out, s), singles / f"s{s}")


def test_cli_seeds_writes_each_folder_and_refuses_bad_seeds(tmp_path, capsys):
    out = tmp_path / "cli"
    code = cli.main(["train", "--scene", "small", "--episode-steps", "10", "--episodes", "1",
                     "--perception", "truth", "--record-every", "0", "--seeds", "0,2",
                     "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "seed 0:" in printed and "seed 2:" in printed and "over 2 seeds" in printed
    assert f"walter train --resume {out} --episodes 2" in printed.split("next:")[1]
    assert (out / "seed-0" / "summary.json").is_file() and (out / "seed-2" / "summary.json").is_file()
    for bad in (["--seeds", "0,x"], ["--seeds", "1,1"], ["--seeds=-1"],
                ["--seeds", "0,1", "--seed", "3"]):
        assert cli.main(["train", *bad, "--out", str(tmp_path / "bad")]) == 2
        assert "--seed" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
