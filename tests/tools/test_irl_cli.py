"""``walter irl synth`` → ``walter irl`` end to end (tiny models), and bad input: one line,
exit 2, nothing written."""
import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from modules.constants import MODULES
from tools.cli.main import main
from tools.experiments import irl
from tools.experiments.trajectories import read_trajectories, write_trajectories

SMALL = ["--model-layouts", "3", "--model-poses-per-layout", "400"]


@pytest.fixture(scope="module")
def synth_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("irl") / "walk.parquet"
    status = main(["irl", "synth", "--episodes", "4", "--seed", "5", "--tau", "0.4",
                   "--weights", "litter=3,obstacle=1,walkway=1", "--discounts",
                   "litter=0.8,obstacle=0.6,walkway=0.7", "--out", str(path), *SMALL])
    assert status == 0
    return path


def test_synth_writes_the_documented_schema_with_the_truth(synth_file):
    table = pq.read_table(synth_file)
    assert table.num_rows == 4 * 325
    for m in MODULES:
        assert table.schema.field(f"state_{m}").type == pa.int64()
        assert table.schema.field(f"active_{m}").type == pa.bool_()
    meta = json.loads(table.schema.metadata[b"walter"])
    assert meta["truth"]["weights"] == {"litter": 3.0, "obstacle": 1.0, "walkway": 1.0}
    assert meta["truth"]["tau"] == 0.4 and meta["model"]["layouts"] == 3
    cols = table.to_pydict()
    assert set(cols["action"]) <= set(range(5)) and len(set(cols["episode"])) == 4
    active = np.array([[cols[f"active_{m}"][i] for m in MODULES] for i in range(0, 1300, 325)])
    assert set(active.sum(1)) <= {2, 3}


def test_fit_writes_estimates_intervals_and_figure(synth_file, tmp_path, capsys):
    out = tmp_path / "fit"
    assert main(["irl", str(synth_file), "--out", str(out), "--bootstrap", "2",
                 "--surface-points", "2"]) == 0
    result = json.loads((out / "irl.json").read_text())
    active = set(result["modules"])
    assert active and active <= set(MODULES)
    for m in active:
        e = result["estimates"][m]
        assert {"weight", "discount", "weight_ci95", "discount_ci95", "weight_over_tau"} <= set(e)
        assert 0 <= e["discount"] <= 0.99 and len(e["discount_ci95"]) == 2
    assert sum(e["weight"] for e in result["estimates"].values()) == pytest.approx(len(active))
    assert result["log_likelihood"] > result["log_likelihood_uniform"]
    assert set(result["errors"]) == active and result["truth"]["tau"] == 0.4
    assert (out / "irl.png").stat().st_size > 20_000
    assert "true weight" in capsys.readouterr().out


def test_a_run_dir_is_read_through_its_trajectory_file(synth_file, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "trajectories.parquet").write_bytes(synth_file.read_bytes())
    assert read_trajectories(run).steps.states.shape == read_trajectories(synth_file).steps.states.shape


def test_synth_does_not_depend_on_the_batch():
    models = irl.module_models("default", irl.ModelConfig(layouts=2, poses_per_layout=200))
    cfg = irl.SynthConfig(episodes=3, episode_steps=20, seed=2)
    one, three = irl.synth_episodes(cfg, models, batch=1), irl.synth_episodes(cfg, models, batch=3)
    for k in one:
        np.testing.assert_array_equal(one[k], three[k])
    other = irl.synth_episodes(irl.SynthConfig(episodes=3, episode_steps=20, seed=3), models)
    assert not np.array_equal(other["action"], one["action"])


def _bad(tmp_path, capsys, argv):
    out = tmp_path / "never"
    status = main([*argv, "--out", str(out)]) if "synth" not in argv else main(argv)
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1, err
    assert not out.exists()
    return err


def _rewrite(src, dst, fn):
    table = pq.read_table(src)
    table = fn(table)
    pq.write_table(table, dst)
    return dst


@pytest.mark.parametrize("name, fn, message", [
    ("missing_action", lambda t: t.drop(["action"]), "missing column 'action'"),
    ("no_states", lambda t: t.drop([f"state_{m}" for m in MODULES]), "no state column"),
    ("empty", lambda t: t.slice(0, 0), "empty"),
    ("state_range", lambda t: t.set_column(t.schema.get_field_index("state_litter"), "state_litter",
                                           pa.array(np.full(t.num_rows, 441))), "must be in 0..440"),
    ("action_range", lambda t: t.set_column(t.schema.get_field_index("action"), "action",
                                            pa.array(np.full(t.num_rows, -1))), "must be in 0..4"),
    ("float_action", lambda t: t.set_column(t.schema.get_field_index("action"), "action",
                                            pa.array(np.zeros(t.num_rows))), "must be integers"),
    ("null_state", lambda t: t.set_column(
        t.schema.get_field_index("state_walkway"), "state_walkway",
        pa.array([None] * t.num_rows, pa.int64())).set_column(
        t.schema.get_field_index("active_walkway"), "active_walkway",
        pa.array(np.ones(t.num_rows, bool))), "is null at row 0"),
    ("unknown_module", lambda t: t.append_column("state_litterr", pa.array(np.zeros(t.num_rows, int))),
     "unknown column 'state_litterr'"),
])
def test_bad_trajectory_files_are_one_line_errors(synth_file, tmp_path, capsys, name, fn, message):
    path = _rewrite(synth_file, tmp_path / f"{name}.parquet", fn)
    assert message in _bad(tmp_path, capsys, ["irl", str(path)])


def test_not_a_file_or_not_parquet(tmp_path, capsys):
    junk = tmp_path / "junk.parquet"
    junk.write_text("not parquet")
    assert "not a readable Parquet file" in _bad(tmp_path, capsys, ["irl", str(junk)])
    assert "no such file" in _bad(tmp_path, capsys, ["irl", str(tmp_path / "nope.parquet")])
    assert "without trajectories.parquet" in _bad(tmp_path, capsys, ["irl", str(tmp_path)])


@pytest.mark.parametrize("argv, message", [
    (["--weights", "litter=1,obstacle=1"], "missing ['walkway']"),
    (["--discounts", "litter=0.9,obstacle=0.9,walkway=1"], "must be in [0, 1)"),
    (["--tau", "0"], "tau=0.0: must be a number > 0"),
])
def test_bad_synth_options_are_one_line_errors(tmp_path, capsys, argv, message):
    out = tmp_path / "s.parquet"
    assert message in _bad(tmp_path, capsys, ["irl", "synth", *argv, "--out", str(out), *SMALL])
    assert not out.exists()


def test_roundtrip_keeps_steps_and_metadata(tmp_path):
    cols = {"episode": np.array([0, 0, 1]), "action": np.array([4, 0, 2]),
            "state_walkway": np.array([5, 440, 0]), "state_litter": np.array([1, 2, 3]),
            "active_litter": np.array([True, False, True])}
    write_trajectories(tmp_path / "t.parquet", cols, {"source": "user"})
    traj = read_trajectories(tmp_path / "t.parquet")
    assert traj.modules == ("litter", "walkway") and traj.meta["source"] == "user"
    np.testing.assert_array_equal(traj.steps.states, [[1, 5], [-1, 440], [3, 0]])
    np.testing.assert_array_equal(traj.steps.actions, [4, 0, 2])


def test_study_writes_one_row_per_episode_count_and_refuses_a_second_run(tmp_path, capsys):
    out = tmp_path / "study"
    args = ["irl", "study", "--draws", "2", "--episodes", "3,6", "--bootstrap", "2", "--seed", "4",
            "--out", str(out), *SMALL]
    assert main(args) == 0
    study = json.loads((out / "study.json").read_text())
    assert (out / "recovery.png").stat().st_size > 0
    text = json.dumps(study)
    assert "NaN" not in text and "Infinity" not in text
    before = (out / "study.json").read_bytes()
    capsys.readouterr()
    assert main(args) == 2                       # a finished study is never overwritten
    assert "not empty" in capsys.readouterr().err
    assert (out / "study.json").read_bytes() == before
