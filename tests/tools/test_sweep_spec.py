"""walter sweep without Ray: spec validation, cell expansion, metrics, aggregation, CLI errors."""
import json
import socket
import subprocess
import sys
import threading

import pytest

from modules.errors import UserError
from tools.cli.main import main
from tools.experiments import sweep as sw
from tools.experiments.sweep_spec import build_sweep, cell_names, first_difference, load_sweep

TRAIN = {"command": "train", "base": {"perception": "truth", "episodes": 2, "episode_steps": 10},
         "grid": {"seed": [0, 1], "learner": ["beta=0.1", "oracle"]}}


def spec(**over):
    s = json.loads(json.dumps(TRAIN))
    for k, v in over.items():
        s[k] = v
    return s


def test_product_and_zip_axes_expand_in_spec_order():
    s = spec(grid={"seed": [0, 1]}, zip={"learner": ["beta=0.1", "variance", "naive"],
                                          "alpha": [0.1, 0.2, 0.3]})
    sweep = build_sweep(s)
    assert len(sweep.cells) == 6
    assert sweep.axes == ("seed", "learner", "alpha")
    pairs = [(c.config.seed, c.config.learner, c.config.alpha) for c in sweep.cells]
    assert pairs == [(0, "beta=0.1", 0.1), (0, "variance", 0.2), (0, "naive", 0.3),
                     (1, "beta=0.1", 0.1), (1, "variance", 0.2), (1, "naive", 0.3)]
    assert sweep.cells[1].name == "seed=0,learner=variance,alpha=0.2"
    assert all(c.config.episodes == 2 and c.config.perception == "truth" for c in sweep.cells)


def test_several_zip_tables_are_separate_axes():
    s = spec(grid={"seed": [3]}, zip=[{"alpha": [0.1, 0.2]}, {"gamma": [0.5, 0.8, 0.9]}])
    cells = build_sweep(s).cells
    assert [(c.config.alpha, c.config.gamma) for c in cells] == [
        (a, g) for a in (0.1, 0.2) for g in (0.5, 0.8, 0.9)]


def test_values_take_the_types_of_the_commands_options():
    from tools.experiments.sweep_spec import convert
    from typing import Literal, Optional
    assert convert(float, 1) == 1.0 and isinstance(convert(float, 1), float)
    assert convert(tuple[int, ...], "2, 3") == (2, 3) == convert(tuple[int, ...], [2, 3])
    assert convert(Optional[int], 4) == 4
    assert convert(Literal["a", "b"], "b") == "b"
    for tp, bad in ((int, 2.0), (int, False), (str, 3), (bool, 1), (tuple[float, ...], [1, "x"])):
        with pytest.raises(ValueError):
            convert(tp, bad)


def test_values_go_through_the_commands_own_option_types():
    s = {"command": "eval-gaze", "base": {"episodes": 1, "growth": [1.0]},   # noise swept
         "grid": {"noise": [[0.5, 1.0], [2.0]], "schedulers": ["uncertainty,random"]}}
    cells = build_sweep(s).cells
    assert [c.config.noise for c in cells] == [(0.5, 1.0), (2.0,)]
    assert cells[0].config.schedulers == ("uncertainty", "random")
    assert cells[0].name == "noise=0.5+1.0,schedulers=uncertainty-random"
    grid = build_sweep({"command": "gridworld", "base": {"learners": ["oracle", "naive"]},
                        "grid": {"seed": [0]}}).cells[0].config
    assert grid.learners == ("oracle", "naive")


def test_policy_paths_are_made_absolute(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cell = build_sweep({"command": "eval-gaze", "grid": {"policy": ["runs/p"]}}).cells[0]
    assert cell.extras == {"policy": str(tmp_path / "runs" / "p")}
    assert cell.config_dict()["policy"] == str(tmp_path / "runs" / "p")


@pytest.mark.parametrize("over, words", [
    ({"base": {"episodez": 3}}, ["unknown key 'episodez'", "allowed:", "episodes"]),
    ({"base": {"episode-steps": 3}}, ["'episode-steps'", "write it 'episode_steps'"]),
    ({"base": {"out": "x"}}, ["'out' is set by the sweep"]),
    ({"base": {"episodes": "many"}}, ["[base] episodes = \"many\"", "expected an integer"]),
    ({"base": {"episodes": 2.5}}, ["[base] episodes = 2.5", "expected an integer"]),
    ({"base": {"episodes": True}}, ["[base] episodes = true", "expected an integer"]),
    ({"base": {"episodes": 0}}, ["cell seed=0,learner=beta=0.1: episodes=0", ">= 1"]),
    ({"base": {"perception": "psychic"}}, ["[base] perception = \"psychic\"",
                                           "must be one of rendered, privileged, truth"]),
    ({"base": {"active_counts": []}}, ["[base] active_counts = []", "non-empty list"]),
    ({"base": {"active_counts": "2,x"}}, ["active_counts", "expected a list of int"]),
    ({"grid": {"learner": ["beta=0.1", "bogus"]}}, ["cell learner=bogus:", "allowed: beta=<float>"]),
    ({"grid": {"seed": [0]}, "zip": {"learner": ["oracle", "beta=x"], "alpha": [0.1, 0.2]}},
     ["cell seed=0,learner=beta=x,alpha=0.2", "beta=x"]),
    ({"grid": {"seed": [0]}, "zip": {"learner": ["oracle"], "alpha": [2.0]}},
     ["cell seed=0,learner=oracle,alpha=2.0", "alpha=2.0"]),
    ({"grid": {"seed": [0]}, "zip": {"learner": ["oracle", "naive"], "alpha": [0.1]}},
     ["different lengths", "[1, 2]"]),
    ({"grid": {}}, ["empty grid"]),
    ({"base": {"seeds": "0,0"}}, ["cell seed=0,learner=beta=0.1: seeds = '0,0'", "distinct"]),
    ({"base": {"seeds": "a,b"}}, ["seeds = 'a,b'", "comma-separated"]),
    ({"grid": {"seed": []}}, ["[grid] seed = []", "empty axis"]),
    ({"grid": {"seed": 3}}, ["[grid] seed = 3", "must be a list"]),
    ({"grid": {"seed": [0], "episodes": [1]}}, ["'episodes' is in both [base] and [grid]"]),
    ({"command": "dance"}, ["command='dance'", "train, gridworld, eval-gaze"]),
    ({"extra": 1}, ["unknown top-level key 'extra'"]),
])
def test_bad_specs_are_refused_with_one_line_naming_the_problem(over, words):
    with pytest.raises(UserError) as err:
        build_sweep(spec(**over))
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_spec_file_errors_name_the_file(tmp_path):
    with pytest.raises(UserError, match="cannot read"):
        load_sweep(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("command = \n")
    with pytest.raises(UserError, match="bad.toml.*not valid TOML"):
        load_sweep(bad)
    dates = tmp_path / "dates.toml"
    dates.write_text('command = "train"\n[grid]\nseed = [1979-05-27]\n')
    with pytest.raises(UserError, match="allowed are numbers"):
        load_sweep(dates)


def test_cell_names_are_unique_and_folder_safe():
    names = cell_names([{"scene": "a/b c"}, {"scene": "a-b-c"}, {"seed": 1}])
    assert names == ["scene=a-b-c~0", "scene=a-b-c~1", "seed=1"]
    assert all("/" not in n and " " not in n for n in names)


def test_first_difference_names_the_key():
    assert first_difference({"a": {"b": 1}}, {"a": {"b": 1}}) is None
    assert first_difference({"a": {"b": 1}}, {"a": {"b": 2}}) == "a.b = 1 there, 2 here"
    assert first_difference({"a": 1}, {}) == 'a = 1 there, "<absent>" here'


def _cell(name, learner, seed, metrics, status="done"):
    return {"name": name, "config": {"learner": learner, "seed": seed, "episodes": 5},
            "status": status, "error": None, "metrics": metrics}


def test_aggregate_groups_cells_differing_only_in_seed_with_t_intervals():
    cells = [_cell("a0", "oracle", 0, {"x": 1.0, "y": None}),
             _cell("a1", "oracle", 1, {"x": 2.0, "y": 5.0}),
             _cell("a2", "oracle", 2, {"x": 3.0, "y": 7.0}),
             _cell("b0", "naive", 0, {"x": 10.0}),
             _cell("b1", "naive", 1, {"x": 99.0}, status="failed")]
    groups = sw.aggregate("train", cells)
    assert [g["label"] for g in groups] == ["learner=oracle", "learner=naive"]
    a, b = groups
    assert a["config"] == {"learner": "oracle", "episodes": 5} and a["n"] == 3
    assert a["cells"] == ["a0", "a1", "a2"]
    # by hand: mean 2, s = 1, t_{0.975, 2} = 4.302653 -> 4.302653 / sqrt(3) = 2.484138
    assert a["metrics"]["x"]["mean"] == pytest.approx(2.0)
    assert a["metrics"]["x"]["ci95"] == pytest.approx(2.484138, abs=1e-6)
    # y: one cell has no value (None): mean of 5, 7; s = sqrt(2); t_{0.975,1} = 12.7062
    assert a["metrics"]["y"]["n"] == 2
    assert a["metrics"]["y"]["ci95"] == pytest.approx(12.706205, rel=1e-6)
    # the failed cell is left out; one cell: no interval (null, not NaN)
    assert b["n"] == 1 and b["metrics"]["x"] == {"mean": 10.0, "ci95": None, "n": 1}
    json.dumps(groups, allow_nan=False)


def test_single_group_is_labelled_all():
    groups = sw.aggregate("train", [_cell("a", "oracle", 0, {"x": 1.0}),
                                    _cell("b", "oracle", 1, {"x": 1.0})])
    assert [g["label"] for g in groups] == ["all"]


def test_gridworld_cell_writes_a_run_folder_and_reads_its_metrics(tmp_path):
    cell = build_sweep({"command": "gridworld", "base": {
        "episodes": 30, "seeds": [0, 1], "workers": 1, "eval_points": 2,
        "learners": ["beta=0.1", "oracle"]}, "grid": {"seed": [4]}}).cells[0]
    record = sw.run_cell("gridworld", cell, str(tmp_path / "c"))
    assert record["status"] == "done", record["error"]
    metrics = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert record["metrics"]["final.oracle.reward_per_step.mean"] == \
        metrics["final"]["oracle"]["reward_per_step"]["mean"]
    assert record["metrics"]["mean_estimate_on_paid.beta=0.1.food.mean"] == \
        metrics["mean_estimate_on_paid"]["beta=0.1"]["food"]["mean"]
    assert json.loads((tmp_path / "c" / "cell.json").read_text())["metrics"] == record["metrics"]
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == [
        ".walter.lock", "cell.json", "fig6.png", "metrics.json", "run.rrd"]


def test_a_raising_cell_is_recorded_as_failed(tmp_path):
    cell = build_sweep({"command": "eval-gaze", "grid": {"policy": [str(tmp_path / "nope")]}}).cells[0]
    record = sw.run_cell("eval-gaze", cell, str(tmp_path / "c"))
    assert record["status"] == "failed"
    assert record["error"].startswith("UserError: --policy") and "no checkpoint.npz" in record["error"]
    assert "Traceback" in (tmp_path / "c" / "error.txt").read_text()


# -- the command line, before Ray: one line, exit 2, nothing written ---------------------------
def _write_spec(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def _run(argv, capsys):
    code = main(["sweep", *map(str, argv)])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.parametrize("text", [
    'command = "train"\n[grid]\nseed = []\n',
    'command = "train"\n[base]\nepisodes = 0\n[grid]\nseed = [0]\n',
    'command = "train"\n[grid]\nlearner = ["variance", "betta=0.1"]\n',
])
def test_cli_refuses_bad_specs_before_writing(tmp_path, capsys, text):
    code, err = _run([_write_spec(tmp_path, text), "--out", tmp_path / "out"], capsys)
    assert code == 2 and len(err) == 1 and err[0].startswith("walter sweep: error:")
    assert not (tmp_path / "out").exists()


def test_cli_refuses_a_non_empty_out_and_a_resume_of_a_non_sweep(tmp_path, capsys):
    spec_path = _write_spec(tmp_path, 'command = "train"\n[grid]\nseed = [0]\n')
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep.txt").write_text("mine")
    code, err = _run([spec_path, "--out", tmp_path / "out"], capsys)
    assert code == 2 and "not empty" in err[0] and "--resume" in err[0]
    code, err = _run([spec_path, "--out", tmp_path / "out", "--resume"], capsys)
    assert code == 2 and "not a sweep folder" in err[0]
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["keep.txt"]


def test_cli_resume_refuses_another_spec(tmp_path, capsys):
    spec_path = _write_spec(tmp_path, 'command = "train"\n[grid]\nseed = [0, 1]\n')
    (tmp_path / "out").mkdir()
    saved = build_sweep({"command": "train", "grid": {"seed": [0]}}).spec
    (tmp_path / "out" / "spec.json").write_text(json.dumps(saved))
    code, err = _run([spec_path, "--out", tmp_path / "out", "--resume"], capsys)
    assert code == 2 and "spec differs" in err[0] and "grid.seed = [0] there, [0, 1] here" in err[0]


def _not_ray_listener():
    """A TCP server on 127.0.0.1 that accepts and hangs up without answering (not Ray)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    threading.Thread(target=lambda: srv.accept()[0].close(), daemon=True).start()
    return srv


@pytest.mark.parametrize("kind", ["format", "refused", "not_ray", "max_parallel"])
def test_cli_refuses_a_bad_address_or_max_parallel_before_writing(tmp_path, capsys, kind):
    spec_path = _write_spec(tmp_path, 'command = "train"\n[grid]\nseed = [0]\n')
    extra, srv = [], None
    if kind == "format":
        extra = ["--address", "nohost"]
    elif kind == "refused":
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]          # closed again: nothing listens there
        extra = ["--address", f"127.0.0.1:{port}"]
    elif kind == "not_ray":
        srv = _not_ray_listener()
        extra = ["--address", f"127.0.0.1:{srv.getsockname()[1]}"]
    else:
        extra = ["--max-parallel", "0"]
    try:
        code, err = _run([spec_path, "--out", tmp_path / "out", *extra], capsys)
    finally:
        if srv is not None:
            srv.close()
    assert code == 2 and len(err) == 1, err
    assert {"format": "expected HOST:PORT", "refused": "cannot reach",
            "not_ray": "no Ray cluster answers", "max_parallel": "must be an integer >= 1"}[kind] in err[0]
    assert not (tmp_path / "out").exists()


def test_walter_help_does_not_import_ray():
    code = "import sys; from tools.cli.main import build_parser; build_parser(); print('ray' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_sweep_png_shows_every_group(tmp_path):
    cells = [_cell(f"{l}{s}", l, s, {"reward_estimates.walkway.mean_estimate_on_paid": 0.5 + s / 10,
                                    "behaviour.learned.on_walkway_fraction": 0.2 * s})
             for l in ("oracle", "naive") for s in range(3)]
    for c in cells:
        c["config"]["rewards"] = "litter=4,obstacle=1,walkway=0.8"
    result = {"command": "train", "cells": cells, "groups": sw.aggregate("train", cells)}
    sw.write_figure("train", result, tmp_path / "sweep.png")
    import matplotlib.image as mpimg
    img = mpimg.imread(tmp_path / "sweep.png")
    assert img.shape[0] > 300 and img.shape[1] > 600
    assert img[..., :3].std() > 0.05   # not a blank canvas
