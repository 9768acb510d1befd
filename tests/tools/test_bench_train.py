"""walter bench train writes bench.json beside its table (numbers are not asserted: benchmarks)."""
import json

from tools import cli


def test_bench_train_writes_bench_json(tmp_path, capsys):
    out = tmp_path / "bench"
    assert cli.main(["bench", "train", "--steps", "5", "--modes", "truth,privileged",
                     "--seeds", "2", "--scene", "small", "--no-recording", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "decision steps/s" in printed and "lock-step privileged, 2 seeds" in printed
    bench = json.loads((out / "bench.json").read_text())
    assert set(bench["modes"]) == {"truth", "privileged"}
    for mode in bench["modes"].values():
        assert {"steps_per_s", "ms_per_step", "episode_start_s"} <= set(mode)
        assert mode["steps_per_s"] > 0 and mode["episode_start_s"] > 0
    assert bench["lockstep"]["seeds"] == 2 and bench["lockstep"]["agent_steps_per_s"] > 0
    assert 0 < bench["cpu_share"] and "rendered_over_bare_render" in bench


def test_bench_train_measures_the_recording_share(tmp_path, capsys):
    out = tmp_path / "bench"
    assert cli.main(["bench", "train", "--steps", "3", "--modes", "rendered", "--seeds", "0",
                     "--scene", "small", "--out", str(out)]) == 0
    rec = json.loads((out / "bench.json").read_text())["recording"]
    assert rec["log_ms_per_step"] > 0 and rec["share_of_step"] > 0


def test_bench_train_refuses_bad_modes(tmp_path, capsys):
    assert cli.main(["bench", "train", "--modes", "fast", "--out", str(tmp_path / "b")]) == 2
    assert "--modes" in capsys.readouterr().err and not (tmp_path / "b").exists()
