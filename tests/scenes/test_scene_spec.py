"""Scene specs and templates: presets build and compile, bad input is a one-line error."""
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest
from dm_control import mjcf

from scenes.arena import SidewalkArena
from scenes.spec import ASSETS_DIR, load_spec, preset_names

ROOT = Path(__file__).resolve().parents[2]


def test_presets_exist_and_include_default():
    assert {"default", "turns", "sparse", "small"} <= set(preset_names())
    assert load_spec("default").layout.litter_count == (35, 40)


@pytest.mark.parametrize("name", preset_names())
def test_every_preset_builds_and_compiles(name):
    arena = SidewalkArena(name)
    physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
    names = [physics.model.body(i).name for i in range(physics.model.nbody)]
    assert sum("litter" in n for n in names) == len(arena.layout.litter_xy)
    assert sum("obstacle" in n for n in names) == len(arena.layout.obstacle_xy)
    lo, hi = load_spec(name).layout.litter_count
    assert lo <= len(arena.layout.litter_xy) <= hi


def _write(tmp_path, text, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD_SPECS = {
    "unknown key": ("[objects]\nlitter_cnt = [1, 2]\n", "litter_cnt"),
    "unknown section": ("[walkways]\nlength_m = 10.0\n", "walkways"),
    "wrong type": ("[walkway]\nlength_m = \"long\"\n", "length_m"),
    "empty range": ("[objects]\nobstacle_count = [9, 3]\n", "obstacle_count"),
    "bad value": ("[walkway]\nwidth_m = -1.0\n", "width_m"),
    "separation too small": ("[objects]\nradius_m = 0.5\n", "[objects] min_separation_m"),
    "missing template": ("[templates]\nlitter = \"nope.xml\"\n", "litter"),
    "not toml": ("[walkway\n", "TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_bad_spec_is_value_error_naming_file_and_field(tmp_path, case):
    text, field = BAD_SPECS[case]
    path = _write(tmp_path, text)
    with pytest.raises(ValueError) as err:
        load_spec(path)
    msg = str(err.value)
    assert str(path) in msg and field in msg and "\n" not in msg


BROKEN_TEMPLATES = {
    "not xml": ("<mujoco><worldbody>", "not valid MJCF"),
    "unknown element": ("<mujoco><worldbody><gem name='shape'/></worldbody></mujoco>", "not valid MJCF"),
    "no shape geom": ("<mujoco><worldbody><geom name='blob' size='0.2'/></worldbody></mujoco>", "shape"),
}


@pytest.mark.parametrize("case", sorted(BROKEN_TEMPLATES))
def test_broken_template_is_value_error(tmp_path, case):
    xml, needle = BROKEN_TEMPLATES[case]
    _write(tmp_path, xml, "broken.xml")
    path = _write(tmp_path, "[templates]\nobstacle = \"broken.xml\"\n")
    with pytest.raises(ValueError, match=needle) as err:
        load_spec(path)
    assert "obstacle" in str(err.value) and "\n" not in str(err.value)


def test_walkway_template_must_be_a_box(tmp_path):
    _write(tmp_path, "<mujoco><worldbody><geom name='segment' type='sphere' size='1'/>"
                     "</worldbody></mujoco>", "walk.xml")
    path = _write(tmp_path, "[templates]\nwalkway = \"walk.xml\"\n")
    with pytest.raises(ValueError, match="box"):
        load_spec(path)


def test_shipped_templates_are_plain_mjcf():
    for xml in (ASSETS_DIR / "templates").glob("*.xml"):
        mujoco.MjModel.from_xml_path(str(xml))


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tools", "scene", *args], cwd=ROOT,
                          capture_output=True, text=True, env={**__import__("os").environ,
                                                               "PYTHONPATH": str(ROOT)})


@pytest.mark.parametrize("case", ["empty range", "unknown key", "missing template"])
def test_cli_bad_spec_exit_2_one_line_nothing_written(tmp_path, case):
    path = _write(tmp_path, BAD_SPECS[case][0])
    out = tmp_path / "out"
    res = _cli("build", str(path), "--out", str(out))
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and BAD_SPECS[case][1] in res.stderr
    assert not out.exists()


def test_cli_broken_template_and_unknown_preset(tmp_path):
    _write(tmp_path, "<mujoco><worldbody>", "broken.xml")
    path = _write(tmp_path, "[templates]\nlitter = \"broken.xml\"\n")
    for spec in (str(path), "no_such_preset"):
        res = _cli("build", spec, "--out", str(tmp_path / "out"))
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_cli_unplaceable_objects_name_the_spec(tmp_path):
    path = _write(tmp_path, "[walkway]\nlength_m = 12.0\n[objects]\nlitter_count = [80, 80]\n")
    res = _cli("build", str(path), "--out", str(tmp_path / "out"))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert str(path) in res.stderr and "cannot place" in res.stderr
    assert not (tmp_path / "out").exists()


def test_cli_presets_lists_every_preset_with_description():
    res = _cli("presets")
    assert res.returncode == 0
    lines = res.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == preset_names()
    assert all(len(line.split()) > 3 for line in lines)
