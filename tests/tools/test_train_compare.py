"""walter compare: behaviour groups and hit fractions from hand-made summaries."""
import json

import pytest

from tools import cli
from tools.experiments import compare as tc


def _row(ep, active, litter=0, hit=0, near=0, on=0.0):
    return {"episode": ep, "active": list(active), "litter_collected": litter,
            "obstacles_hit": hit, "obstacle_hit_steps": 2 * hit, "obstacles_passed_near": near,
            "obstacle_hit_fraction": hit / near if near else None, "on_walkway_fraction": on}


def _write(folder, rows, policy="softmax"):
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({
        "config": {"policy": policy, "learner": "beta=0.1", "perception": "truth"},
        "episodes": rows, "reward_estimates": {}}))
    return folder


def test_initial_learned_and_random_groups(tmp_path):
    rows = [_row(0, ("litter", "walkway"), litter=1, on=0.2),
            _row(1, ("obstacle", "walkway"), hit=3, near=4, on=0.4),
            _row(2, ("litter", "obstacle"), litter=5, hit=1, near=10),
            _row(3, ("litter", "obstacle", "walkway"), litter=7, hit=0, near=0, on=1.0)]
    run = _write(tmp_path / "run", rows)
    rnd = _write(tmp_path / "rnd", rows[:2], policy="random")
    res = tc.compare([run, rnd], window=2)
    init, learned = res["run"]["groups"]["initial"], res["run"]["groups"]["learned"]
    assert set(res["rnd"]["groups"]) == {"random"}
    assert init["litter_collected"]["mean"] == 1.0            # episode 0 only has litter on
    assert init["obstacles_hit"]["mean"] == 3.0
    assert init["obstacle_hit_fraction"]["mean"] == 0.75
    assert learned["litter_collected"]["mean"] == 6.0
    assert learned["obstacle_hit_fraction"]["mean"] == pytest.approx(1 / 10)   # Σ hit / Σ near
    assert learned["on_walkway_fraction"]["mean"] == 1.0
    assert "hit / passed" in tc.format_table(res)


def test_missing_summary_is_one_line_error(tmp_path, capsys):
    assert cli.main(["compare", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "nope" in err and "summary.json" in err


def test_cli_writes_json_and_figure(tmp_path, capsys):
    run = _write(tmp_path / "run", [_row(0, ("obstacle", "walkway"), hit=1, near=2, on=0.5)])
    assert cli.main(["compare", str(run), "--labels", "mine", "--out", str(tmp_path / "o")]) == 0
    assert "mine / initial" in capsys.readouterr().out
    saved = json.loads((tmp_path / "o" / "compare.json").read_text())
    assert saved["mine"]["groups"]["learned"]["obstacle_hit_fraction"]["mean"] == 0.5
    assert (tmp_path / "o" / "compare.png").stat().st_size > 5_000
