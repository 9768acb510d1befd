"""RerunSink basics: file lifetime, config, curves, per-step scalars (read back with rrd_read)."""
import json

import numpy as np
import pytest

from tools.cli.args import add_dataclass_args, dataclass_from_args
from tools.recording.sink import RecordingConfig, RerunSink
from tools.recording.read import read_rrd


def test_config_curves_and_scalars_round_trip(tmp_path):
    path = tmp_path / "run.rrd"
    rng = np.random.default_rng(0)
    curve = rng.normal(size=40)
    with RerunSink(path, blueprint=None) as sink:
        sink.log_config({"seed": 3, "modules": ["litter", "walkway"]})
        sink.log_curves("gridworld/oracle", "episode", np.arange(40), {"reward_per_step": curve})
        for t in range(12):
            sink.log_scalars({"reward/G": 0.5 * t}, step=t, episode=t // 4, sim_time_s=0.3 * t,
                             speed=1.0)
        assert not path.exists(), "the final file appears only on close"
    rec = read_rrd(path)
    assert {"/config", "/gridworld/oracle/reward_per_step", "/reward/G", "/speed"} <= set(
        rec.entity_paths())
    config_text = rec.text("config")
    assert json.loads(config_text.strip("`\njson")) == {"seed": 3, "modules": ["litter", "walkway"]}
    assert rec.row_counts("gridworld/oracle/reward_per_step")["episode"] == 40
    t, v = rec.scalars("gridworld/oracle/reward_per_step", "episode")
    np.testing.assert_array_equal(t, np.arange(40))
    np.testing.assert_allclose(v, curve)
    assert rec.row_counts("reward/G") == {"step": 12, "episode": 12, "sim_time": 12}
    t, g = rec.scalars("reward/G", "sim_time")
    np.testing.assert_allclose(t, 0.3 * np.arange(12), atol=1e-9)
    np.testing.assert_allclose(g, 0.5 * np.arange(12))
    assert not [p for p in tmp_path.iterdir() if p.name != "run.rrd"], "temp file left behind"


def test_keyboard_interrupt_leaves_readable_recording(tmp_path):
    path = tmp_path / "run.rrd"
    with pytest.raises(KeyboardInterrupt):
        with RerunSink(path) as sink:
            for t in range(30):
                sink.log_scalars({"reward/G": float(t)}, step=t)
                if t == 20:
                    raise KeyboardInterrupt
    rec = read_rrd(path)
    t, g = rec.scalars("reward/G")
    np.testing.assert_array_equal(t, np.arange(21))
    assert rec.blueprints, "default blueprint saved into the recording"


def test_two_sinks_in_one_process_are_separate(tmp_path):
    with RerunSink(tmp_path / "a.rrd", blueprint=None) as a, \
            RerunSink(tmp_path / "b.rrd", blueprint=None) as b:
        a.log_scalars({"only/a": 1.0}, step=0)
        b.log_scalars({"only/b": 2.0}, step=0)
    ra, rb = read_rrd(tmp_path / "a.rrd"), read_rrd(tmp_path / "b.rrd")
    assert "/only/a" in ra.entity_paths() and "/only/b" not in ra.entity_paths()
    assert "/only/b" in rb.entity_paths() and "/only/a" not in rb.entity_paths()
    assert ra.recording_id != rb.recording_id


@pytest.mark.parametrize("kwargs, field", [({"image_every": 0}, "image_every"),
                                           ({"jpeg_quality": 0}, "jpeg_quality")])
def test_bad_arguments_raise_value_error(tmp_path, kwargs, field):
    with pytest.raises(ValueError, match=field):
        RerunSink(tmp_path / "run.rrd", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_bad_path_and_bad_files(tmp_path):
    with pytest.raises(ValueError, match="must end in .rrd"):
        RerunSink(tmp_path / "run.txt")
    with pytest.raises(ValueError, match="does not exist"):
        RerunSink(tmp_path / "missing" / "run.rrd")
    with pytest.raises(ValueError, match="no such"):
        read_rrd(tmp_path / "nope.rrd")
    (tmp_path / "bad.rrd").write_bytes(b"not a recording at all")
    with pytest.raises(ValueError, match="not a readable"):
        read_rrd(tmp_path / "bad.rrd")


def test_curve_shape_mismatch_is_rejected(tmp_path):
    with RerunSink(tmp_path / "run.rrd", blueprint=None) as sink:
        with pytest.raises(ValueError, match="shape"):
            sink.log_curves("x", "episode", np.arange(3), {"y": np.zeros(4)})


def test_unclosed_sink_is_finalized_at_interpreter_exit(tmp_path):
    """A script that dies by an uncaught Ctrl-C without closing the sink still leaves run.rrd."""
    import subprocess
    import sys

    path = tmp_path / "run.rrd"
    script = (f"from tools.recording.sink import RerunSink\n"
              f"sink = RerunSink({str(path)!r})\n"
              f"for t in range(5):\n"
              f"    sink.log_scalars({{'reward/G': t}}, step=t)\n"
              f"raise KeyboardInterrupt\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=str(__import__("pathlib").Path(__file__).parents[2]), timeout=120)
    assert proc.returncode != 0 and "KeyboardInterrupt" in proc.stderr
    t, g = read_rrd(path).scalars("reward/G")
    np.testing.assert_array_equal(t, np.arange(5))
    assert [p.name for p in tmp_path.iterdir()] == ["run.rrd"]


def test_recording_config_from_cli_options(tmp_path):
    import argparse

    parser = argparse.ArgumentParser()
    add_dataclass_args(parser, RecordingConfig)
    assert "k-th decision step" in parser.format_help()
    config = dataclass_from_args(RecordingConfig, parser.parse_args(["--image-every", "3"]))
    assert config == RecordingConfig(image_every=3)
    with RerunSink.from_config(tmp_path / "run.rrd", config, blueprint=None) as sink:
        assert sink.image_every == 3 and sink.jpeg_quality == 75
    with pytest.raises(ValueError, match="image_every=0"):
        RecordingConfig(image_every=0)
    with pytest.raises(ValueError, match="jpeg_quality=101"):
        RecordingConfig(jpeg_quality=101)
