"""``walter eval-vision`` and ``walter bench vision`` end to end on tiny real runs."""
import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from modules.vision.draw import text_strip_px

ROUTINES = ("litter", "obstacle", "walkway")
OBJECT_ERRS = ("angle_error_deg", "distance_error_m", "distance_error_rel")
WALKWAY_ERRS = ("offset_error_m", "heading_error_deg")


def walter(*args):
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "tools", *args], capture_output=True,
                          text=True, env=env)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ev") / "run"
    res = walter("eval-vision", "--scenes", "2", "--frames", "15", "--seed", "7",
                 "--sheet-frames", "8", "--out", str(out))
    return res, out


@pytest.mark.render
def test_vision_json_has_every_key_and_sane_values(tiny_run):
    res, out = tiny_run
    assert res.returncode == 0, res.stderr
    rep = json.loads((out / "vision.json").read_text())
    assert rep["n_frames"] == 30 and len(rep["scene_seeds"]) == 2
    assert sum(rep["gaze_frames"].values()) == 30
    for k in ROUTINES:
        block = rep[k]
        assert 20 <= block["n"] <= 30, (k, block["n"])
        assert block["detection_rate"] > 0.8, (k, block["detection_rate"])
        assert 0.0 <= block["bin_exact"] <= block["bin_within_1"] <= 1.0
        assert block["bin_within_1"] > 0.8, (k, block["bin_within_1"])
        for err in (WALKWAY_ERRS if k == "walkway" else OBJECT_ERRS):
            med, p90 = block[f"{err}_median"], block[f"{err}_p90"]
            assert 0.0 <= med <= p90 and np.isfinite(p90), (k, err, med, p90)
        assert block["bands"] and all("n" in b for b in block["bands"].values())
        assert sum(b["n"] for b in block["bands"].values()) == block["n"]
        assert set(block["by_gaze"]) <= {"ahead", "fixate", "random"}
    # sanity bounds far looser than the issue targets: a broken pipeline fails them
    assert rep["litter"]["angle_error_deg_median"] < 5.0
    assert rep["obstacle"]["distance_error_rel_median"] < 0.2
    assert rep["walkway"]["offset_error_m_median"] < 0.3
    for k in ("litter", "obstacle"):
        sub = rep[k]["fov_within_10m"]
        assert 0 < sub["n"] <= rep[k]["n"]
        assert 0.0 <= rep[k]["nearest_hidden_rate"] <= 1.0
        assert 0.0 <= sub["picked_other_rate"] <= 0.2  # mostly the right object
    targets = rep["targets"]
    assert len(targets) == 6
    for name, t in targets.items():
        assert set(t) == {"target", "subset", "measured", "margin", "n", "pass"}, name
        assert isinstance(t["pass"], bool) and np.isfinite(t["measured"])
    assert targets["litter_bin_within_1"]["measured"] == rep["litter"]["fov_within_10m"]["bin_within_1"]
    assert rep["all_targets_pass"] == all(t["pass"] for t in targets.values())
    assert rep["cost"]["render_ms"] > 0 and rep["cost"]["all_three_to_render"] > 0
    assert "target" in res.stdout and "walkway" in res.stdout


@pytest.mark.render
def test_figures_are_nontrivial_images(tiny_run):
    res, out = tiny_run
    assert res.returncode == 0, res.stderr
    sheet = cv2.imread(str(out / "frames.png"))
    assert sheet is not None
    # 8 tiles of (estimates strip + 96 * 3 + truth strip 40) x (128 * 3) in 4 columns
    strip = text_strip_px(3)
    assert sheet.shape == (2 * (strip + 96 * 3 + 40), 4 * 128 * 3, 3)
    assert sheet.std() > 20 and len(np.unique(sheet.reshape(-1, 3), axis=0)) > 100
    assert np.median(sheet[:strip, : 128 * 3]) < 40, "estimates on a dark strip"
    top = sheet[strip: strip + 96 * 3 // 2, : 128 * 3]   # sky in the first tile
    assert (top[..., 0].astype(int) > top[..., 2]).mean() > 0.5  # BGR: blue-ish sky
    errors = cv2.imread(str(out / "errors.png"))
    assert errors is not None and errors.shape[0] > 500 and errors.shape[1] > 1000
    assert errors.std() > 10
    assert not any(p.name.endswith(".tmp") for p in out.iterdir())


@pytest.mark.parametrize("args, needle", [
    (["--scenes", "0"], "scenes"),
    (["--frames", "0"], "frames"),
    (["--frames", "-2"], "frames"),
    (["--frames", "400"], "frames"),
    (["--scene", "no_such_preset"], "no_such_preset"),
    (["--width", "4"], "width"),
    (["--fixate-fraction", "0.9", "--random-gaze-fraction", "0.5"], "fixate_fraction"),
    (["--scenes", "two"], "scenes"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, args, needle):
    out = tmp_path / "never"
    res = walter("eval-vision", *args, "--out", str(out))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert not out.exists()


def test_unwritable_out_is_one_line_exit_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = walter("eval-vision", "--scenes", "1", "--frames", "1", "--out", str(blocker / "sub"))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "--out" in res.stderr
    if os.geteuid() != 0:  # root ignores directory permissions
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        res = walter("eval-vision", "--scenes", "1", "--frames", "1", "--out", str(ro))
        assert res.returncode == 2 and not any(ro.iterdir())


@pytest.mark.render
def test_bench_vision_prints_ratios_to_the_render():
    res = walter("bench", "vision", "--frames", "3", "--repeats", "1")
    assert res.returncode == 0, res.stderr
    rows = {line.split()[0]: line for line in res.stdout.splitlines()[2:]}
    assert {"render", "ego", "litter", "obstacle", "walkway", "all"} <= set(rows)
    assert rows["render"].rstrip().endswith("1.000x")
    ratios = [float(line.split()[-1].rstrip("x")) for line in rows.values()]
    assert all(r > 0 for r in ratios)
    bad = walter("bench", "vision", "--frames", "0")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_recording_holds_estimates_and_truth_per_frame(tiny_run):
    res, out = tiny_run
    assert res.returncode == 0, res.stderr
    from tools.recording.read import read_rrd
    rec = read_rrd(out / "run.rrd")
    rep = json.loads((out / "vision.json").read_text())
    for name in ("litter", "obstacle", "walkway"):
        frames, seen = rec.scalars(f"vision/{name}/seen", timeline="step")
        assert len(frames) == rep[name]["n"] + rep[name].get("n_absent", 0)
        _, est = rec.scalars(f"vision/{name}/estimate/" + ("offset_m" if name == "walkway" else "distance_m"),
                             timeline="step")
        assert np.isfinite(est[seen > 0]).all() and np.isnan(est[seen == 0]).all()
