"""Bad input to every command: exit status 2, exactly one line on stderr naming the problem,
no traceback, nothing on stdout, and nothing written (the --out folder stays absent or
unchanged, and so does every fixture file and the working directory).

The cases run in-process through ``tools.cli.main.main`` (fast); the probes of issue 12 are
among them (marked "#12"). Placeholders in an argv: ``{out}`` a fresh absent folder,
``{file}`` a regular file, ``{full}`` a folder holding a file, ``{seeds_<name>}`` a folder of
seed-<s>/ run folders (lock-step runs), ``{S:name}`` a scene spec of
``SPECS``, ``{R:name}`` a train run folder of ``RUNS``, ``{C:name}`` a compare input of
``SUMMARIES``, ``{P:name}`` a --policy folder of ``POLICIES``, ``{rrd}`` / ``{badrrd}`` a good
and a corrupt recording, ``{locked}`` a folder another writer holds, ``{port}`` a taken port.
"""
from __future__ import annotations

import io
import json
import shutil
import socket
from pathlib import Path

import numpy as np
import pytest

from tools.cli.main import main
from tools.experiments import io as wio

TINY = ["--perception", "privileged", "--scene", "small", "--episodes", "2",
        "--episode-steps", "8", "--record-every", "1", "--checkpoint-every", "1"]
TINY_RENDERED = ["--perception", "rendered", *TINY[2:]]

SPECS = {   # name -> (file text or bytes, needle in the error)
    "unknown_key": ("[walkway]\nlenght_m = 10.0\n", "lenght_m"),
    "unknown_section": ("[walkways]\nlength_m = 10.0\n", "walkways"),
    "wrong_type": ("[walkway]\nlength_m = \"long\"\n", "length_m"),
    "empty_range": ("[objects]\nobstacle_count = [9, 3]\n", "obstacle_count"),
    "negative_width": ("[walkway]\nwidth_m = -1.0\n", "width_m"),
    "unplaceable": ("[walkway]\nlength_m = 12.0\n[objects]\nlitter_count = [80, 80]\n",
                    "cannot place"),                                           # 12
    "obstacles_10000": ("[objects]\nobstacle_count = [10000, 10000]\n", "at most 200"),  # 12
    "segment_0.0001": ("[walkway]\nsegment_length_m = 0.0001\n", "segment_length_m"),  # 12
    "walkway_too_long": ("[walkway]\nlength_m = 1e7\nsegment_length_m = 1e6\n", "length_m"),
    "missing_template": ("[templates]\nlitter = \"nope.xml\"\n", "nope.xml"),     # 12
    "broken_template": ("[templates]\nlitter = \"broken.xml\"\n", "not valid MJCF"),
    "template_no_shape": ("[templates]\nobstacle = \"noshape.xml\"\n", "no geom named"),
    "template_too_thin": ("[templates]\nwalkway = \"thin.xml\"\n", "half thickness"),  # 12
    "not_utf8": (b"\xff\xfe[walkway]\n", "UTF-8"),                              # 12
    "not_toml": ("[walkway\n", "TOML"),
    "seed_too_large": ("seed = 5000000000\n", "seed"),                          # 12
    "separation_too_small": ("[objects]\nradius_m = 0.5\n", "min_separation_m"),
    # explicit walkway pieces (issue 17)
    "piece_kind": ("[[walkway.piece]]\nkind = \"spiral\"\nlength_m = 20.0\n", "spiral"),
    "piece_no_length": ("[[walkway.piece]]\nkind = \"arc\"\n", "length_m missing"),
    "piece_unknown_key": ("[[walkway.piece]]\nkind = \"arc\"\nlength_m = 20.0\nradius_m = 3.0\n",
                          "radius_m"),
    "piece_tight_arc": ("[[walkway.piece]]\nkind = \"straight\"\nlength_m = 20.0\n"
                        "[[walkway.piece]]\nkind = \"arc\"\nlength_m = 1.0\nturn_deg = 180.0\n",
                        "arc radius"),
    "piece_corner_170": ("[[walkway.piece]]\nkind = \"straight\"\nlength_m = 20.0\n"
                         "[[walkway.piece]]\nkind = \"straight\"\nlength_m = 20.0\n"
                         "turn_deg = 170.0\n", "turn_deg"),
    "pieces_overlap": ("[[walkway.piece]]\nkind = \"arc\"\nlength_m = 31.5\nturn_deg = 360.0\n"
                       "[[walkway.piece]]\nkind = \"straight\"\nlength_m = 10.0\n",
                       "overlaps itself"),
    "pieces_and_polyline": ("[walkway]\nsegment_length_m = 5.0\n[[walkway.piece]]\n"
                            "kind = \"straight\"\nlength_m = 20.0\n", "not both"),
    "pieces_length": ("[walkway]\nlength_m = 50.0\n[[walkway.piece]]\nkind = \"straight\"\n"
                      "length_m = 20.0\n", "pieces' total"),
}
IRL_SPECS = {   # specs walter irl refuses: its world (scenes.kinematic) needs disc-shaped props
    "box_props": ("[templates]\nlitter = \"box.xml\"\n", "cannot be simulated without MuJoCo"),
}
LOOKS = {   # specs whose colours the visual routines cannot separate (issue 17)
    "green_litter": ("[templates]\nlitter = \"green.xml\"\n", "cannot be told from the grass"),
    "grey_obstacle": ("[templates]\nobstacle = \"grey.xml\"\n", "too grey"),
    "dark_litter": ("[templates]\nlitter = \"dark.xml\"\n", "too dark"),
    "blue_litter": ("[templates]\nlitter = \"blue.xml\"\n", "cannot be told from the obstacle"),
    "red_walkway": ("[templates]\nwalkway = \"redway.xml\"\n", "grey walkway"),
    "textured_litter": ("[templates]\nlitter = \"textured.xml\"\n", "textured material"),
}
_PROP = "<mujoco><worldbody><geom name='shape' type='cylinder' size='0.2 0.25' {}/></worldbody></mujoco>"
TEMPLATES = {
    "green.xml": _PROP.format("rgba='0.3 0.6 0.15 1'"),
    "grey.xml": _PROP.format("rgba='0.6 0.6 0.62 1'"),
    "dark.xml": _PROP.format("rgba='0.2 0.02 0.15 1'"),
    "blue.xml": _PROP.format("rgba='0.15 0.45 0.95 1'"),
    "redway.xml": "<mujoco><worldbody><geom name='segment' type='box' size='1 1 0.005' "
                  "rgba='0.7 0.2 0.2 1'/></worldbody></mujoco>",
    "textured.xml": "<mujoco><asset><texture name='t' type='2d' builtin='checker' width='8' "
                    "height='8' rgb1='1 0 0' rgb2='0 0 1'/><material name='m' texture='t'/>"
                    "</asset><worldbody><geom name='shape' type='cylinder' size='0.2 0.25' "
                    "material='m'/></worldbody></mujoco>",
    "broken.xml": "<mujoco><worldbody>",
    "box.xml": "<mujoco><worldbody><geom name='shape' type='box' size='0.2 0.2 0.2'/></worldbody></mujoco>",
    "noshape.xml": "<mujoco><worldbody><geom name='other' size='0.1'/></worldbody></mujoco>",
    "thin.xml": "<mujoco><worldbody><geom name='segment' type='box' size='1 1 1e-12'/>"
                "</worldbody></mujoco>",
}


def _config_set(**changes):
    def mutate(run: Path) -> None:
        cfg = json.loads((run / "config.json").read_text())
        cfg.update(changes)
        (run / "config.json").write_text(json.dumps(cfg))
    return mutate


def _config_drop(key):
    def mutate(run: Path) -> None:
        cfg = json.loads((run / "config.json").read_text())
        del cfg[key]
        (run / "config.json").write_text(json.dumps(cfg))
    return mutate


def _write(name, data):
    def mutate(run: Path) -> None:
        (run / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    return mutate


def _remove(name):
    return lambda run: (run / name).unlink()


def _truncate_checkpoint(run: Path) -> None:
    data = (run / "checkpoint.npz").read_bytes()
    (run / "checkpoint.npz").write_bytes(data[: len(data) // 2])


def _pickled_checkpoint(run: Path) -> None:
    np.savez(run / "checkpoint.npz", meta=np.array([{"a": 1}], dtype=object))


def _checkpoint_arrays(**changes):
    def mutate(run: Path) -> None:
        with np.load(run / "checkpoint.npz") as d:
            arrays = {k: np.array(d[k]) for k in d.files}
        for key, value in changes.items():
            arrays[key] = value(arrays) if callable(value) else value
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        (run / "checkpoint.npz").write_bytes(buf.getvalue())
    return mutate


def _meta(**changes):
    def edit(arrays):
        meta = json.loads(str(arrays["meta"]))
        meta.update(changes)
        return np.array(json.dumps(meta))
    return edit


RUNS = {   # name -> (mutation of a finished tiny run, needle)
    "config_wrong_type": (_config_set(episodes="5"), "episodes"),                # 12
    "config_wrong_type_float": (_config_set(alpha="0.1"), "alpha"),
    "config_bool_for_int": (_config_set(seed=True), "seed"),
    "config_bad_value": (_config_set(learner="magic"), "magic"),
    "config_negative": (_config_set(episode_steps=-3), "episode_steps"),
    "config_unknown_field": (_config_set(colour="red"), "colour"),
    "config_missing_field": (_config_drop("seed"), "seed"),
    "config_scene_gone": (_config_set(scene="no_such_scene"), "no_such_scene"),
    "config_nan": (_write("config.json", '{"alpha": NaN}'), "NaN"),
    "config_not_json": (_write("config.json", "{"), "not valid JSON"),
    "config_not_object": (_write("config.json", "[1, 2]"), "JSON object"),
    "config_not_utf8": (_write("config.json", b"\xff\xfe{}"), "UTF-8"),
    "config_absent": (_remove("config.json"), "no config.json"),
    "checkpoint_absent": (_remove("checkpoint.npz"), "no checkpoint.npz"),
    "checkpoint_garbage": (_write("checkpoint.npz", b"not a zip file"), "corrupt"),
    "checkpoint_truncated": (_truncate_checkpoint, "corrupt"),
    "checkpoint_pickled": (_pickled_checkpoint, "never loads"),                  # 12
    "checkpoint_other_run": (_config_set(rewards="litter=1"), "another run"),
    "checkpoint_wrong_shape": (_checkpoint_arrays(q=np.zeros((3, 4))), "corrupt"),
    "checkpoint_missing_table": (_checkpoint_arrays(r_hat=None), "corrupt"),
    "checkpoint_rows_mismatch": (_checkpoint_arrays(meta=_meta(next_episode=7)), "corrupt"),
    "checkpoint_meta_not_json": (_checkpoint_arrays(meta=np.array("x")), "corrupt"),
    "checkpoint_meta_rows_not_list": (_checkpoint_arrays(meta=_meta(rows=3)), "corrupt"),
    "recording_garbage": (_write("run.rrd", b"RRF2 garbage"), "run.rrd"),
    "recording_truncated": (lambda run: (run / "run.rrd").write_bytes(
        (run / "run.rrd").read_bytes()[:5000]), "run.rrd"),
}


def _summary(rows=None, **top):
    rows = [{"episode": 0, "active": ["litter", "obstacle", "walkway"], "litter_collected": 1,
             "obstacles_hit": 0, "obstacle_hit_steps": 0, "obstacles_passed_near": 2,
             "obstacle_hit_fraction": 0.0, "on_walkway_fraction": 0.5}] if rows is None else rows
    s = {"config": {"policy": "softmax", "learner": "beta=0.1", "perception": "truth"},
         "episodes": rows, "reward_estimates": {}}
    s.update(top)
    return json.dumps(s)


SUMMARIES = {   # name -> (summary.json text/bytes or None for no file, needle)
    "no_summary": (None, "no summary.json"),
    "not_json": ("{", "not valid JSON"),                                         # 12
    "nan": ('{"config": {}, "episodes": [], "x": NaN}', "NaN"),
    "not_object": ("[]", "JSON object"),
    "episodes_not_list": (_summary(rows={"a": 1}), "episodes"),
    "row_not_object": (_summary(rows=[3]), "episodes[0]"),
    "row_without_active": (_summary(rows=[{"litter_collected": 1}]), "active"),
    "row_litter_text": (_summary(rows=[{"active": ["litter"], "litter_collected": "one"}]),
                        "litter_collected"),
    "row_fraction_text": (_summary(rows=[{"active": ["walkway"], "on_walkway_fraction": "x"}]),
                          "on_walkway_fraction"),
    "estimates_not_object": (_summary(reward_estimates=[1]), "reward_estimates"),
    "estimate_text": (_summary(reward_estimates={"litter": {"normalised_rms_error": "low"}}),
                      "normalised_rms_error"),
    "config_missing": ('{"episodes": []}', "config"),
    "not_utf8": (b"\xff\xfe{}", "UTF-8"),
    "good": (_summary(), None),
}


def _save_q(path: Path, q) -> None:
    np.savez(path, q=q)


POLICIES = {   # name -> (writer of RUN/checkpoint.npz or None, needle)
    "absent": (None, "no checkpoint.npz"),
    "garbage": (lambda p: p.write_bytes(b"not a zip"), "unreadable"),
    "truncated": (lambda p: (_save_q(p, np.zeros((3, 441, 5))),
                             p.write_bytes(p.read_bytes()[:300])), "unreadable"),     # 12
    "pickled": (lambda p: np.savez(p, q=np.array([{"a": 1}], dtype=object)), "never loads"),
    "no_q": (lambda p: np.savez(p, r_hat=np.zeros(3)), "unreadable"),
    "wrong_shape": (lambda p: _save_q(p, np.zeros((3, 5))), "shape"),
    "nan_q": (lambda p: _save_q(p, np.full((3, 441, 5), np.nan)), "finite"),
}

S, R, C, P = "{S:%s}", "{R:%s}", "{C:%s}", "{P:%s}"

CASES: list[tuple[str, list[str], str]] = [
    # --- walter itself -------------------------------------------------------------
    ("no command", [], "COMMAND"),
    ("unknown command", ["nonsense"], "nonsense"),
    ("unknown global option", ["--bogus", "train"], "--bogus"),
    # --- train: options --------------------------------------------------------------
    ("train episodes 0", ["train", "--episodes", "0", "--out", "{out}"], "episodes"),
    ("train gaze-horizon 0", ["train", "--gaze-horizon", "0", "--out", "{out}"], "gaze_horizon=0"),
    ("train episodes -1", ["train", "--episodes", "-1", "--out", "{out}"], "episodes"),
    ("train episodes text", ["train", "--episodes", "x", "--out", "{out}"], "--episodes"),
    ("train episodes float", ["train", "--episodes", "1.5", "--out", "{out}"], "--episodes"),
    ("train episode-steps 0", ["train", "--episode-steps", "0", "--out", "{out}"], "episode_steps"),
    ("train checkpoint-every 0", ["train", "--checkpoint-every", "0", "--out", "{out}"],
     "checkpoint_every"),
    ("train record-every -1", ["train", "--record-every", "-1", "--out", "{out}"], "record_every"),
    ("train image-every 0", ["train", "--image-every", "0", "--out", "{out}"], "image_every"),
    ("train perception", ["train", "--perception", "xray", "--out", "{out}"], "xray"),
    ("train gaze", ["train", "--gaze", "stare", "--out", "{out}"], "stare"),
    ("train policy", ["train", "--policy", "greedy", "--out", "{out}"], "greedy"),
    ("train learner unknown", ["train", "--learner", "magic", "--out", "{out}"], "magic"),
    ("train learner beta=0", ["train", "--learner", "beta=0", "--out", "{out}"], "beta"),
    ("train learner beta=x", ["train", "--learner", "beta=x", "--out", "{out}"], "beta"),
    ("train learner beta=-1", ["train", "--learner", "beta=-1", "--out", "{out}"], "beta"),
    ("train alpha 0", ["train", "--alpha", "0", "--out", "{out}"], "alpha"),
    ("train alpha 1.5", ["train", "--alpha", "1.5", "--out", "{out}"], "alpha"),
    ("train alpha nan", ["train", "--alpha", "nan", "--out", "{out}"], "alpha"),
    ("train gamma 1", ["train", "--gamma", "1", "--out", "{out}"], "gamma"),
    ("train gamma -0.1", ["train", "--gamma", "-0.1", "--out", "{out}"], "gamma"),
    ("train tau-start 0", ["train", "--tau-start", "0", "--out", "{out}"], "tau"),
    ("train tau-end inf", ["train", "--tau-end", "inf", "--out", "{out}"], "tau"),           # 12
    ("train tau-decay 0", ["train", "--tau-decay-episodes", "0", "--out", "{out}"], "decay"),
    ("train init-low -inf", ["train", "--init-low", "-inf", "--out", "{out}"], "init_low"),  # 12
    ("train init-low > high", ["train", "--init-low", "2", "--init-high", "1", "--out", "{out}"],
     "init_low"),
    ("train init-high nan", ["train", "--init-high", "nan", "--out", "{out}"], "init_high"),
    ("train q-init-scale", ["train", "--q-init-scale", "huge", "--out", "{out}"], "huge"),
    ("train active-counts 0", ["train", "--active-counts", "0", "--out", "{out}"], "count"),  # 12
    ("train active-counts 4", ["train", "--active-counts", "4", "--out", "{out}"], "count"),
    ("train active-counts text", ["train", "--active-counts", "x", "--out", "{out}"],
     "--active-counts"),
    ("train active-counts empty", ["train", "--active-counts", ",", "--out", "{out}"],
     "--active-counts"),
    ("train rewards text", ["train", "--rewards", "litter=x", "--out", "{out}"], "rewards"),
    ("train rewards module", ["train", "--rewards", "food=1", "--out", "{out}"], "food"),
    ("train rewards no =", ["train", "--rewards", "litter", "--out", "{out}"], "rewards"),
    ("train rewards twice", ["train", "--rewards", "litter=1,litter=2", "--out", "{out}"], "twice"),
    ("train rewards inf", ["train", "--rewards", "walkway=inf", "--out", "{out}"], "finite"),
    ("train rewards empty", ["train", "--rewards", "", "--out", "{out}"], "rewards"),
    ("train object-field 0", ["train", "--object-field-deg", "0", "--out", "{out}"],
     "object_field_deg"),
    ("train object-field 200", ["train", "--object-field-deg", "200", "--out", "{out}"],
     "object_field_deg"),
    ("train object-field nan", ["train", "--object-field-deg", "nan", "--out", "{out}"],
     "object_field_deg"),
    ("train seed -1", ["train", "--seed", "-1", "--out", "{out}"], "seed"),                  # 12
    ("train seed text", ["train", "--seed", "x", "--out", "{out}"], "--seed"),
    ("train unknown option", ["train", "--bogus-option", "1", "--out", "{out}"], "bogus"),
    ("train default out bad", ["train", "--episodes", "0"], "episodes"),
    ("train scene preset", ["train", "--scene", "nosuchpreset", "--out", "{out}"],
     "nosuchpreset"),                                                                          # 12
    # --- train: output folder ---------------------------------------------------------
    ("train out empty text", ["train", *TINY, "--out", ""], "--out ''"),                   # 12
    ("train out is a file", ["train", *TINY, "--out", "{file}"], "not a folder"),
    ("train out not empty", ["train", *TINY, "--out", "{full}"], "not empty"),             # 12
    ("train out under a file", ["train", *TINY, "--out", "{file}/sub"], "--out"),
    ("train out locked", ["train", *TINY, "--force", "--out", "{locked}"], "in use"),      # 12
    ("train out finished run", ["train", *TINY, "--out", R % "good"], "--resume"),
    ("train force keeps run on bad scene", ["train", *TINY, "--force", "--scene",
                                            S % "missing_template", "--out", R % "good"],
     "nope.xml"),                                                                              # 12
    ("train force keeps run on bad option", ["train", *TINY, "--force", "--seed", "-2",
                                             "--out", R % "good"], "seed"),
    # --- train: resume ------------------------------------------------------------------
    ("resume no folder", ["train", "--resume", "{out}"], "no such run folder"),
    ("resume empty folder", ["train", "--resume", "{full}"], "no config.json"),
    ("resume empty text", ["train", "--resume", ""], "--resume ''"),
    ("resume with other option", ["train", "--resume", R % "good", "--seed", "5"],
     "only --episodes"),
    ("resume with other out", ["train", "--resume", R % "good", "--out", "{out}"], "--out"),
    ("resume with force", ["train", "--resume", R % "good", "--force"], "--force"),
    # --- train --seeds (lock-step runs, one folder per seed) ---------------------------
    ("train seeds text", ["train", *TINY, "--seeds", "0,x", "--out", "{out}"], "--seeds"),
    ("train seeds repeated", ["train", *TINY, "--seeds", "1,1", "--out", "{out}"], "--seeds"),
    ("train seeds negative", ["train", *TINY, "--seeds=-1", "--out", "{out}"], "--seeds"),
    ("train seeds empty", ["train", *TINY, "--seeds", "", "--out", "{out}"], "--seeds"),
    ("train seeds with seed", ["train", *TINY, "--seeds", "0,1", "--seed", "3", "--out",
                               "{out}"], "--seed"),
    ("train seeds bad option", ["train", *TINY, "--seeds", "0,1", "--alpha", "2", "--out",
                                "{out}"], "alpha"),
    ("train seeds bad scene", ["train", *TINY, "--seeds", "0,1", "--scene", S % "unplaceable",
                               "--out", "{out}"], "cannot place"),
    ("train seeds out is a file", ["train", *TINY, "--seeds", "0,1", "--out", "{file}"],
     "not a folder"),
    ("train seeds folder not empty", ["train", *TINY, "--seeds", "0,1", "--out",
                                      "{seeds_full}"], "seed-1"),
    ("train seeds folder locked", ["train", *TINY, "--seeds", "0,1", "--force", "--out",
                                   "{seeds_locked}"], "in use"),
    ("resume seeds absent", ["train", "--resume", "{full}", "--seeds", "0"], "no such run folder"),
    ("resume seeds one corrupt", ["train", "--resume", "{seeds_corrupt}"], "not valid JSON"),
    ("resume seeds other options", ["train", "--resume", "{seeds_mixed}"], "share"),
    ("resume seeds with force", ["train", "--resume", "{seeds_mixed}", "--force"], "--force"),
    ("resume episodes 0", ["train", "--resume", R % "good", "--episodes", "0"], "episodes"),
    ("resume locked", ["train", "--resume", "{locked_run}"], "in use"),                    # 12
] + [
    (f"resume {name}", ["train", "--resume", R % name], needle)
    for name, (_, needle) in RUNS.items()
] + [
    (f"train spec {name}", ["train", *TINY, "--scene", S % name, "--out", "{out}"], needle)
    for name, (_, needle) in SPECS.items()
] + [
    # --- gridworld ------------------------------------------------------------------------
    ("gridworld episodes 0", ["gridworld", "--episodes", "0", "--out", "{out}"], "episodes"),
    ("gridworld episodes text", ["gridworld", "--episodes", "ten", "--out", "{out}"], "--episodes"),
    ("gridworld seeds repeated", ["gridworld", "--seeds", "0,0", "--out", "{out}"], "seeds"),
    ("gridworld learner unknown", ["gridworld", "--learners", "beta=0.1,magic", "--out", "{out}"],
     "magic"),
    ("gridworld learner beta=0", ["gridworld", "--learners", "beta=0", "--out", "{out}"], "beta"),
    ("gridworld learners repeat", ["gridworld", "--learners", "oracle,oracle", "--out", "{out}"],
     "repeat"),
    ("gridworld learners empty", ["gridworld", "--learners", ",", "--out", "{out}"], "--learners"),
    ("gridworld reward-noise -1", ["gridworld", "--reward-noise", "-1", "--out", "{out}"],
     "reward_noise"),
    ("gridworld reward-noise nan", ["gridworld", "--reward-noise", "nan", "--out", "{out}"],
     "reward_noise"),
    ("gridworld eval-points 1", ["gridworld", "--eval-points", "1", "--out", "{out}"], "eval_points"),
    ("gridworld workers 0", ["gridworld", "--workers", "0", "--out", "{out}"], "workers"),
    ("gridworld alpha 0", ["gridworld", "--alpha", "0", "--out", "{out}"], "alpha"),
    ("gridworld gamma 1", ["gridworld", "--gamma", "1", "--out", "{out}"], "gamma"),
    ("gridworld tau-end inf", ["gridworld", "--tau-end", "inf", "--out", "{out}"], "tau"),
    ("gridworld active-foods 0", ["gridworld", "--active-foods", "0", "--out", "{out}"], "foods"),
    ("gridworld active-foods 9", ["gridworld", "--active-foods", "9", "--out", "{out}"], "foods"),
    ("gridworld seed -1", ["gridworld", "--seed", "-1", "--out", "{out}"], "seed"),          # 12
    ("gridworld out empty", ["gridworld", "--episodes", "2", "--out", ""], "--out ''"),
    ("gridworld out file", ["gridworld", "--episodes", "2", "--out", "{file}"], "not a folder"),
    ("gridworld out not empty", ["gridworld", "--episodes", "2", "--out", "{full}"], "not empty"),
    ("gridworld out locked", ["gridworld", "--episodes", "2", "--force", "--out", "{locked}"],
     "in use"),
    ("gridworld unknown option", ["gridworld", "--bogus-option", "1", "--out", "{out}"], "bogus"),
    ("gridworld default out bad", ["gridworld", "--seeds", "0,0"], "seeds"),
    # --- compare ----------------------------------------------------------------------------
    ("compare no runs", ["compare"], "RUN_DIR"),
    ("compare missing folder", ["compare", "{out}"], "no summary.json"),
] + [
    (f"compare summary {name}", ["compare", C % name], needle)
    for name, (_, needle) in SUMMARIES.items() if needle
] + [
    ("compare window 0", ["compare", C % "good", "--window", "0"], "window"),
    ("compare window text", ["compare", C % "good", "--window", "x"], "--window"),
    ("compare labels count", ["compare", C % "good", "--labels", "a,b"], "one label per run"),
    ("compare labels repeat", ["compare", C % "good", C % "good_too", "--labels", "a,a"],
     "distinct"),
    ("compare labels empty", ["compare", C % "good", "--labels", ""], "labels"),
    ("compare same run twice", ["compare", C % "good", C % "good"], "twice"),
    ("compare out not empty", ["compare", C % "good", "--out", "{full}"], "not empty"),
    ("compare out file", ["compare", C % "good", "--out", "{file}"], "not a folder"),
    ("compare out empty text", ["compare", C % "good", "--out", ""], "--out ''"),
    # --- eval-gaze --------------------------------------------------------------------------
    ("eval-gaze scheduler", ["eval-gaze", "--schedulers", "uncertainty,fovea", "--out", "{out}"],
     "schedulers="),
    ("eval-gaze schedulers repeat", ["eval-gaze", "--schedulers", "random,random", "--out",
                                     "{out}"], "schedulers="),
    ("eval-gaze noise -1", ["eval-gaze", "--noise", "-1", "--out", "{out}"], "noise="),
    ("eval-gaze noise nan", ["eval-gaze", "--noise", "nan", "--out", "{out}"], "noise="),
    ("eval-gaze growth -1", ["eval-gaze", "--growth", "-1", "--out", "{out}"], "growth="),
    ("eval-gaze growth inf", ["eval-gaze", "--growth", "1,inf", "--out", "{out}"], "growth="),
    ("eval-gaze growth repeat", ["eval-gaze", "--growth", "1,1", "--out", "{out}"], "growth="),
    ("eval-gaze horizon 0", ["eval-gaze", "--gaze-horizon", "0", "--out", "{out}"],
     "gaze_horizon=0"),
    ("eval-gaze price", ["eval-gaze", "--gaze-price", "value", "--out", "{out}"],
     "gaze-price"),
    ("eval-gaze gain with mean", ["eval-gaze", "--gaze-price", "gain", "--expectation", "mean",
                                  "--out", "{out}"], "gain needs expectation='samples'"),
    ("eval-gaze noise and growth swept", ["eval-gaze", "--noise", "0.5,1", "--growth", "1,2",
                                          "--out", "{out}"], "sweep one"),
    ("eval-gaze policies repeat", ["eval-gaze", "--policies", f"{P % 'good'},{P % 'good'}",
                                   "--out", "{out}"], "distinct"),
    ("eval-gaze policies one missing", ["eval-gaze", "--policies",
                                        f"{P % 'good'},{P % 'absent'}", "--out", "{out}"],
     "checkpoint.npz"),
    ("eval-gaze policy and policies", ["eval-gaze", "--policy", P % "good", "--policies",
                                       P % "good", "--out", "{out}"], "not allowed"),
    ("eval-gaze seeds -1", ["eval-gaze", "--seeds", "-1", "--out", "{out}"], "seeds="),
    ("eval-gaze seeds repeat", ["eval-gaze", "--seeds", "0,0", "--out", "{out}"], "seeds="),
    ("eval-gaze episodes 0", ["eval-gaze", "--episodes", "0", "--out", "{out}"], "episodes"),
    ("eval-gaze episode-steps 0", ["eval-gaze", "--episode-steps", "0", "--out", "{out}"],
     "episode_steps"),
    ("eval-gaze steps < fixation frames", ["eval-gaze", "--episode-steps", "5",
                                           "--fixation-frames", "12", "--out", "{out}"],
     "fixation_frames"),                                                                        # 12
    ("eval-gaze tau 0", ["eval-gaze", "--tau", "0", "--out", "{out}"], "tau"),
    ("eval-gaze tau inf", ["eval-gaze", "--tau", "inf", "--out", "{out}"], "tau"),
    ("eval-gaze expectation", ["eval-gaze", "--expectation", "max", "--out", "{out}"], "max"),
    ("eval-gaze perception", ["eval-gaze", "--perception", "truth", "--out", "{out}"], "truth"),
    ("eval-gaze n-samples 0", ["eval-gaze", "--n-samples", "0", "--out", "{out}"], "n_samples"),
    ("eval-gaze train-episodes 0", ["eval-gaze", "--train-episodes", "0", "--out", "{out}"],
     "train_episodes"),
    ("eval-gaze scene", ["eval-gaze", "--policy", P % "good", "--scene", "nosuchpreset",
                         "--out", "{out}"], "nosuchpreset"),
    ("eval-gaze scene spec", ["eval-gaze", "--policy", P % "good", "--scene",
                              S % "unplaceable", "--out", "{out}"], "cannot place"),
    ("eval-gaze out not empty", ["eval-gaze", "--policy", P % "good", "--out", "{full}"],
     "not empty"),
    ("eval-gaze out file", ["eval-gaze", "--policy", P % "good", "--out", "{file}"],
     "not a folder"),
    ("eval-gaze out locked", ["eval-gaze", "--policy", P % "good", "--force", "--out",
                              "{locked}"], "in use"),
] + [
    (f"eval-gaze policy {name}", ["eval-gaze", "--policy", P % name, "--out", "{out}"], needle)
    for name, (_, needle) in POLICIES.items()
] + [
    # --- eval-vision --------------------------------------------------------------------------
    ("eval-vision scenes 0", ["eval-vision", "--scenes", "0", "--out", "{out}"], "scenes"),
    ("eval-vision frames 0", ["eval-vision", "--frames", "0", "--out", "{out}"], "frames"),
    ("eval-vision frames 326", ["eval-vision", "--frames", "326", "--out", "{out}"], "frames"),
    ("eval-vision seed -1", ["eval-vision", "--seed", "-1", "--out", "{out}"], "seed"),
    ("eval-vision width 4", ["eval-vision", "--width", "4", "--out", "{out}"], "width"),
    ("eval-vision fractions", ["eval-vision", "--fixate-fraction", "0.8",
                               "--random-gaze-fraction", "0.5", "--out", "{out}"], "fraction"),
    ("eval-vision sheet-frames 0", ["eval-vision", "--sheet-frames", "0", "--out", "{out}"],
     "sheet_frames"),
    ("eval-vision scene", ["eval-vision", "--scene", "nosuchpreset", "--out", "{out}"],
     "nosuchpreset"),
    ("eval-vision scene spec", ["eval-vision", "--scene", S % "segment_0.0001", "--out",
                                 "{out}"], "segment_length_m"),
    ("eval-vision out not empty", ["eval-vision", "--scenes", "1", "--out", "{full}"],
     "not empty"),
    ("eval-vision out file", ["eval-vision", "--scenes", "1", "--out", "{file}"], "not a folder"),
    # --- scene --------------------------------------------------------------------------------
    ("scene no action", ["scene"], "ACTION"),
    ("scene unknown action", ["scene", "draw"], "draw"),
    ("scene presets extra", ["scene", "presets", "extra"], "extra"),
    ("scene build no out", ["scene", "build", "small"], "--out"),
    ("scene build preset", ["scene", "build", "nosuchpreset", "--out", "{out}"], "nosuchpreset"),
    ("scene build seed -1", ["scene", "build", "small", "--seed", "-1", "--out", "{out}"], "seed"),
    ("scene build seed 2**32", ["scene", "build", "small", "--seed", str(2**32), "--out",
                                "{out}"], "seed"),                                              # 12
    ("scene build ego 0", ["scene", "build", "small", "--ego-width", "0", "--out", "{out}"],
     "ego"),
    ("scene build ego 5000", ["scene", "build", "small", "--ego-height", "5000", "--out",
                              "{out}"], "ego"),
    ("scene build views -1", ["scene", "build", "small", "--views", "-1", "--out", "{out}"],
     "--views"),
    ("scene build views 99", ["scene", "build", "small", "--views", "99", "--out", "{out}"],
     "--views"),
    ("scene build view-steps 0", ["scene", "build", "small", "--view-steps", "0", "--out",
                                  "{out}"], "--view-steps"),
    ("scene build out not empty", ["scene", "build", "small", "--out", "{full}"], "not empty"),
    ("scene build out file", ["scene", "build", "small", "--out", "{file}"], "not a folder"),
    ("scene build out empty", ["scene", "build", "small", "--out", ""], "--out ''"),
] + [
    (f"scene build spec {name}", ["scene", "build", S % name, "--out", "{out}"], needle)
    for name, (_, needle) in SPECS.items()
] + [
    (f"scene build look {name}", ["scene", "build", S % name, "--out", "{out}"], needle)
    for name, (_, needle) in LOOKS.items()
] + [
    (f"eval-vision look {name}", ["eval-vision", "--scenes", "1", "--scene", S % name, "--out",
                                  "{out}"], needle)
    for name, (_, needle) in LOOKS.items()
] + [
    (f"train rendered look {name}", ["train", *TINY_RENDERED, "--scene", S % name, "--out",
                                     "{out}"], needle)
    for name, (_, needle) in LOOKS.items()
] + [
    ("eval-gaze look", ["eval-gaze", "--policy", P % "good", "--scene", S % "green_litter",
                        "--out", "{out}"], "cannot be told from the grass"),
] + [
    # --- scene view (issue 17) -----------------------------------------------------------------
    ("scene view no spec", ["scene", "view"], "SPEC"),
    ("scene view preset", ["scene", "view", "nosuchpreset", "--no-serve", "--out", "{out}"],
     "nosuchpreset"),
    ("scene view seed -1", ["scene", "view", "small", "--seed", "-1", "--no-serve", "--out",
                            "{out}"], "--seed"),
    ("scene view views 99", ["scene", "view", "small", "--views", "99", "--no-serve", "--out",
                             "{out}"], "--views"),
    ("scene view ego 5000", ["scene", "view", "small", "--ego-width", "5000", "--no-serve",
                             "--out", "{out}"], "--ego-width"),
    ("scene view no-serve without out", ["scene", "view", "small", "--no-serve"], "--out"),
    ("scene view out not empty", ["scene", "view", "small", "--no-serve", "--out", "{full}"],
     "not empty"),
    ("scene view out file", ["scene", "view", "small", "--no-serve", "--out", "{file}"],
     "not a folder"),
    ("scene view out locked", ["scene", "view", "small", "--no-serve", "--force", "--out",
                               "{locked}"], "in use"),
    ("scene view port 0", ["scene", "view", "small", "--port", "0"], "--port"),
    ("scene view bind", ["scene", "view", "small", "--web", "--bind", "localhost"], "--bind"),
    ("scene view same ports", ["scene", "view", "small", "--web", "--port", "{free1}",
                               "--web-port", "{free1}"], "must differ"),
    ("scene view port taken", ["scene", "view", "small", "--web", "--port", "{port}",
                               "--web-port", "{free2}"], "already in use"),
] + [
    (f"scene view spec {name}", ["scene", "view", S % name, "--no-serve", "--out", "{out}"],
     needle)
    for name, (_, needle) in {**SPECS, **LOOKS}.items()
] + [
    # --- replay --------------------------------------------------------------------------------
    ("replay missing", ["replay", "{out}"], "no such run folder"),
    ("replay folder without rrd", ["replay", "{full}"], "no run.rrd"),
    ("replay not rrd", ["replay", "{file}"], "not an .rrd"),
    ("replay corrupt rrd", ["replay", "{badrrd}"], "not a readable"),
    ("replay port 0", ["replay", "{rrd}", "--port", "0"], "--port"),
    ("replay web-port 70000", ["replay", "{rrd}", "--web-port", "70000"], "--web-port"),
    ("replay episode -1", ["replay", "{rrd}", "--episode", "-1"], "--episode"),
    ("replay episode absent", ["replay", "{rrd}", "--web", "--episode", "99", "--port",
                               "{free1}", "--web-port", "{free2}"], "episode"),
    ("replay same ports", ["replay", "{rrd}", "--web", "--port", "9999", "--web-port", "9999"],
     "must differ"),
    ("replay port taken", ["replay", "{rrd}", "--web", "--port", "{port}", "--web-port",
                           "{free2}"], "--port"),                                               # 12
    ("replay web-port taken", ["replay", "{rrd}", "--web", "--port", "{free1}", "--web-port",
                               "{port}"], "--web-port"),
    # --- irl -----------------------------------------------------------------------------------
    ("irl no source", ["irl"], "required"),
    ("irl no out", ["irl", "{file}"], "--out"),
    ("irl not parquet", ["irl", "{file}", "--out", "{out}"], "Parquet"),
    ("irl folder without trajectories", ["irl", "{full}", "--out", "{out}"], "trajectories"),
    ("irl synth out not parquet", ["irl", "synth", "--out", "{out}"], ".parquet"),
    ("irl study out not empty", ["irl", "study", "--out", "{full}"], "not empty"),
    ("irl study out locked", ["irl", "study", "--out", "{locked}", "--force"], "in use"),
    ("irl fit scene unknown", ["irl", "{T:walk}", "--scene", "moon", "--out", "{out}"], "moon"),
] + [
    (f"irl {form} spec {name}", [*argv, S % name, "--out", out], needle)
    for name, (_, needle) in IRL_SPECS.items()
    for form, argv, out in (("fit", ["irl", "{T:walk}", "--scene"], "{out}"),
                            ("synth", ["irl", "synth", "--scene"], "{out}.parquet"),
                            ("study", ["irl", "study", "--scene"], "{out}"))
] + [
    # --- bench ----------------------------------------------------------------------------------
    ("bench no name", ["bench"], "BENCH"),
    ("bench unknown", ["bench", "warp"], "warp"),
    ("bench gridworld runs 0", ["bench", "gridworld", "--runs", "0"], "--runs"),
    ("bench gridworld episodes 0", ["bench", "gridworld", "--episodes", "0"], "--episodes"),
    ("bench sink width 0", ["bench", "sink", "--width", "0"], "--width"),                   # 12
    ("bench sink height 0", ["bench", "sink", "--height", "0"], "--height"),
    ("bench sink steps 5", ["bench", "sink", "--steps", "5"], "--steps"),
    ("bench sink image-every 0", ["bench", "sink", "--image-every", "0"], "--image-every"),
    ("bench step steps 0", ["bench", "step", "--steps", "0"], "steps"),
    ("bench step props -1", ["bench", "step", "--props", "-1"], "props"),
    ("bench step seed -1", ["bench", "step", "--seed", "-1"], "seed"),
    ("bench step width 0", ["bench", "step", "--width", "0"], "width"),
    ("bench step scene", ["bench", "step", "--scene", "moon"], "moon"),
    ("bench vision frames 0", ["bench", "vision", "--frames", "0"], "frames"),
    ("bench vision width 4", ["bench", "vision", "--width", "4"], "width"),
    ("bench vision seed -1", ["bench", "vision", "--seed", "-1"], "seed"),
    ("bench vision scene", ["bench", "vision", "--scene", "nosuchpreset"], "nosuchpreset"),
    ("bench train steps 2", ["bench", "train", "--steps", "2"], "--steps"),
    ("bench train seeds -1", ["bench", "train", "--seeds", "-1"], "--seeds"),
    ("bench train out is a file", ["bench", "train", "--modes", "truth", "--out", "{file}"],
     "not a folder"),
    ("bench train out not empty", ["bench", "train", "--modes", "truth", "--out", "{full}"],
     "not empty"),
    ("bench gridworld out not empty", ["bench", "gridworld", "--out", "{full}"], "not empty"),
    ("bench train modes", ["bench", "train", "--modes", "xray"], "--modes"),
    ("bench train scene", ["bench", "train", "--modes", "truth", "--scene", "nosuchpreset"],
     "nosuchpreset"),
    ("bench train scene spec", ["bench", "train", "--modes", "truth", "--scene",
                                S % "obstacles_10000"], "at most 200"),
]


def test_the_suite_has_at_least_150_cases():
    assert len(CASES) >= 150
    assert len({name for name, _, _ in CASES}) == len(CASES)


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory):
    """Every input file the cases refer to (made once; each case checks they stay put)."""
    root = tmp_path_factory.mktemp("inputs")
    specs = root / "specs"
    specs.mkdir()
    for name, text in TEMPLATES.items():
        (specs / name).write_text(text)
    paths = {}
    for name, (text, _) in {**SPECS, **LOOKS, **IRL_SPECS}.items():
        p = specs / f"{name}.toml"
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
        paths[f"S:{name}"] = p
    from tools.experiments.trajectories import write_trajectories
    paths["T:walk"] = root / "walk.parquet"   # a valid trajectory file: 2 steps
    write_trajectories(paths["T:walk"], {"episode": np.array([0, 0]), "action": np.array([1, 2]),
                                         "state_litter": np.array([5, 7])}, {})
    from tools.experiments.train import TrainConfig, train
    good = root / "runs" / "good"
    train(TrainConfig(scene="small", perception="privileged", episodes=2, episode_steps=8,
                      record_every=1, checkpoint_every=1), good, show_progress=False)
    paths["R:good"] = good
    for name, (mutate, _) in RUNS.items():
        run = root / "runs" / name
        shutil.copytree(good, run)
        mutate(run)
        paths[f"R:{name}"] = run
    for name, (text, _) in SUMMARIES.items():
        folder = root / "summaries" / name
        folder.mkdir(parents=True)
        if text is not None:
            (folder / "summary.json").write_bytes(text if isinstance(text, bytes) else text.encode())
        paths[f"C:{name}"] = folder
    paths["C:good_too"] = root / "summaries2" / "good"
    paths["C:good_too"].mkdir(parents=True)
    (paths["C:good_too"] / "summary.json").write_text(_summary())
    good_q = root / "policies" / "good"
    good_q.mkdir(parents=True)
    _save_q(good_q / "checkpoint.npz", np.zeros((3, 441, 5)))
    paths["P:good"] = good_q
    for name, (writer, _) in POLICIES.items():
        folder = root / "policies" / name
        folder.mkdir(parents=True)
        if writer is not None:
            writer(folder / "checkpoint.npz")
        paths[f"P:{name}"] = folder
    paths["file"] = root / "a_file.txt"
    paths["file"].write_text("x")
    paths["full"] = root / "full"
    paths["full"].mkdir()
    (paths["full"] / "keep.txt").write_text("mine")
    paths["rrd"] = good / "run.rrd"
    paths["badrrd"] = root / "bad.rrd"
    paths["badrrd"].write_bytes(b"RRF2 not really")
    locked = wio.open_run_dir(root / "locked")          # held by "another writer"
    seeds = root / "seeds"                               # lock-step run folders
    shutil.copytree(good, seeds / "full" / "seed-1")
    shutil.copytree(good, seeds / "corrupt" / "seed-0")
    shutil.copytree(good, seeds / "corrupt" / "seed-1")
    (seeds / "corrupt" / "seed-1" / "config.json").write_text("{")
    shutil.copytree(good, seeds / "mixed" / "seed-0")
    train(TrainConfig(scene="small", perception="privileged", episodes=2, episode_steps=8,
                      record_every=1, checkpoint_every=1, alpha=0.2, seed=1),
          seeds / "mixed" / "seed-1", show_progress=False)
    seeds_locked = wio.open_run_dir(seeds / "locked" / "seed-1")
    for name in ("full", "corrupt", "mixed", "locked"):
        paths[f"seeds_{name}"] = seeds / name
    shutil.copytree(good, root / "locked_run")
    locked_run = wio.open_run_dir(root / "locked_run", resume=True)
    paths["locked"], paths["locked_run"] = locked.path, locked_run.path
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    paths["port"] = str(sock.getsockname()[1])
    for key in ("free1", "free2"):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            paths[key] = str(probe.getsockname()[1])
    yield root, paths
    sock.close()
    locked.close()
    locked_run.close()
    seeds_locked.close()


def _snapshot(root: Path) -> dict:
    """Every file and folder under ``root`` with its inode, size and mtime (an atomic
    replace changes the inode, a write in place the mtime)."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.lstat()
        out[str(p.relative_to(root))] = (st.st_ino, st.st_size, st.st_mtime_ns)
    return out


def _expand(argv, paths, out):
    def one(arg):
        if arg.startswith("{") and "}" in arg:
            if "},{" in arg:   # a list of fixtures, e.g. --policies RUN,RUN
                return ",".join(one(a) for a in arg.split(","))
            key, rest = arg[1:].split("}", 1)
            return str(out if key == "out" else paths[key]) + rest
        return arg
    return [one(a) for a in argv]


@pytest.mark.parametrize("name, argv, needle", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_nothing_written(name, argv, needle, fixtures, tmp_path,
                                                      monkeypatch, capsys):
    root, paths = fixtures
    monkeypatch.delenv("WALTER_DEBUG", raising=False)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)     # default --out folders would land here
    out = tmp_path / "out"
    before = _snapshot(root)
    try:
        status = main(_expand(argv, paths, out))
    except SystemExit as exc:   # argparse usage errors
        status = exc.code
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2, captured.err
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    assert needle in lines[0], lines[0]
    assert captured.out == ""
    assert not out.exists(), "an output folder was created"
    assert not any(cwd.iterdir()), "something was written into the working directory"
    assert _snapshot(root) == before, "an input or existing folder was changed"
