"""``walter irl``: modular inverse RL — each module's reward weight and discount from walking.

    walter irl TRAJ.parquet|RUN_DIR --out DIR      fit -> irl.json, irl.png
    walter irl synth --weights ... --discounts ... [--tau T] --episodes N --seed S --out TRAJ.parquet
    walter irl study --draws D --episodes 25,50,100,200 --out DIR   recovery -> study.json, recovery.png

The first word after ``irl`` picks the form (``synth``, ``study``, else a trajectory
source), so each form has its own options and ``--help``.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from modules.errors import UserError
from tools.cli.args import OneLineParser, add_dataclass_args, dataclass_from_args, field_docs
from tools.cli.hints import command, next_commands

FIT_OUTPUTS = ("irl.json", "irl.png")
STUDY_OUTPUTS = ("study.json", "recovery.png")

FORMS = ("synth", "study")


def register(sub) -> None:
    parser = sub.add_parser(
        "irl", add_help=False,
        help="modular inverse RL: fit each module's reward weight and discount to trajectories",
        usage="walter irl TRAJ.parquet|RUN_DIR --out DIR [options]\n"
              "       walter irl synth --weights ... --discounts ... --out TRAJ.parquet [options]\n"
              "       walter irl study --out DIR [options]")
    parser.add_argument("-h", "--help", action=_Help, nargs=0, help="show this help and exit")
    parser.add_argument("source", metavar="TRAJ.parquet|RUN_DIR|synth|study")
    parser.add_argument("options", nargs=argparse.REMAINDER)
    parser.set_defaults(func=run)


class _Help(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        print(_fit_parser().format_help())
        print("other forms: walter irl synth --help (synthetic walkers), "
              "walter irl study --help (recovery study)")
        parser.exit()


def _model_args(parser) -> None:
    from tools.experiments.irl_world import ModelConfig  # noqa: PLC0415

    docs = field_docs(ModelConfig)
    for f in dataclasses.fields(ModelConfig):
        if f.name == "object_field_deg":
            continue  # the walker's / the task's: given by --object-field-deg or the file
        parser.add_argument(f"--model-{f.name.replace('_', '-')}", dest=f"model_{f.name}",
                            type=type(f.default), default=argparse.SUPPRESS,
                            help=f"module models: {docs.get(f.name, '')} (default: {f.default})")


def _model_config(args, base: dict | None = None, **extra):
    from tools.experiments.irl_world import ModelConfig  # noqa: PLC0415

    given = dict(base or {})
    given.update({f.name: getattr(args, f"model_{f.name}") for f in dataclasses.fields(ModelConfig)
                  if hasattr(args, f"model_{f.name}")})
    given.update(extra)
    try:
        return ModelConfig(**given)
    except (TypeError, ValueError) as exc:
        raise UserError(f"model config {given}: {exc}") from None


def _fit_parser() -> OneLineParser:
    from modules.irl.fit import FitConfig  # noqa: PLC0415

    p = OneLineParser(prog="walter irl", description=(
        "Maximum-likelihood fit of each active module's reward weight and discount and the "
        "softmax temperature, under softmax arbitration over the summed Q of the active "
        "modules (Eq. 9), with bootstrap 95 % intervals over episodes. Writes irl.json "
        "and irl.png. The trajectory schema is in docs/irl.md."))
    p.add_argument("source", metavar="TRAJ.parquet|RUN_DIR",
                   help="a trajectory file, or a folder holding trajectories.parquet")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true",
                   help="replace the outputs in a non-empty --out (refused without it)")
    add_dataclass_args(p, FitConfig)
    p.add_argument("--scene", default=None, help="scene of the module models (default: the "
                   "file's, else 'default')")
    p.add_argument("--object-field-deg", type=float, default=None, help="nearest-object field "
                   "of the module models (default: the file's, else 180)")
    p.add_argument("--episodes-from", type=int, default=0, metavar="E", help="fit only the "
                   "episodes with id >= E, e.g. the end of a learning run (default: 0 = all)")
    p.add_argument("--surface-points", type=int, default=15, help="grid points per axis of the "
                   "likelihood surfaces in irl.png (0 = no surfaces; default: 15)")
    _model_args(p)
    return p


def _synth_parser() -> OneLineParser:
    from tools.experiments.irl import SynthConfig  # noqa: PLC0415

    p = OneLineParser(prog="walter irl synth", description=(
        "Synthetic walkers in the real sidewalk scenes: actions drawn from the softmax over "
        "the active modules' exact Q (value iteration of each module's model) for the given "
        "weights and discounts. Writes one Parquet trajectory file with the truth in its "
        "metadata."))
    add_dataclass_args(p, SynthConfig)
    p.add_argument("--out", required=True, metavar="TRAJ.parquet", help="trajectory file to write")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    _model_args(p)
    return p


def _study_parser() -> OneLineParser:
    from modules.irl.fit import FitConfig  # noqa: PLC0415
    from tools.experiments.irl import StudyConfig  # noqa: PLC0415

    p = OneLineParser(prog="walter irl study", description=(
        "Recovery study: random true weights and discounts, a synthetic walker for each, "
        "fits on its first N episodes; writes study.json and recovery.png."))
    add_dataclass_args(p, StudyConfig)
    add_dataclass_args(p, FitConfig, skip=("seed",))
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true",
                   help="replace the outputs in a non-empty --out (refused without it)")
    _model_args(p)
    return p


def run(args) -> int:
    if args.source == "synth":
        return run_synth(_synth_parser().parse_args(args.options))
    if args.source == "study":
        return run_study(_study_parser().parse_args(args.options))
    return run_fit(_fit_parser().parse_args([args.source, *args.options]))


def _bar(desc: str, total: int, unit: str):
    from tqdm import tqdm  # noqa: PLC0415

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)


def _models(scene: str, model_cfg):
    from tools.experiments import irl  # noqa: PLC0415

    with _bar("module models", model_cfg.layouts, "layout") as bar:
        return irl.module_models(scene, model_cfg, progress=bar.update)


def run_fit(args) -> int:
    from modules.irl.fit import FitConfig  # noqa: PLC0415
    from tools.experiments import io as wio  # noqa: PLC0415
    from tools.experiments import irl  # noqa: PLC0415
    from tools.experiments.trajectories import read_trajectories, select_episodes  # noqa: PLC0415

    cfg = dataclass_from_args(FitConfig, args)
    if args.surface_points < 0 or args.surface_points == 1:
        raise UserError(f"--surface-points {args.surface_points}: must be 0 or >= 2")
    traj = read_trajectories(args.source)
    if args.episodes_from:
        traj = select_episodes(traj, args.episodes_from)
    meta = traj.meta
    scene = args.scene or meta.get("scene", "default")
    field = args.object_field_deg if args.object_field_deg is not None else meta.get(
        "model", {}).get("object_field_deg", 180.0)
    model_cfg = _model_config(args, meta.get("model"), object_field_deg=field)
    irl.load_layout_config(scene)
    with wio.open_run_dir(args.out, force=args.force, outputs=FIT_OUTPUTS) as run_dir:
        out = run_dir.path
        models = _models(scene, model_cfg)
        with _bar("fit + bootstrap", 1 + cfg.bootstrap, "fit") as bar:
            result = irl.fit_trajectories(traj, models, cfg, progress=lambda: bar.update())
        result.update(source=str(traj.path), scene=scene, model=dataclasses.asdict(model_cfg),
                      fit_config=dataclasses.asdict(cfg), file_meta=meta)
        surf = irl.surfaces(traj, models, result, n=args.surface_points) if args.surface_points else {}
        result["surfaces"] = surf
        wio.write_json(out / "irl.json", result)
        from tools.figures.irl import irl_figure  # noqa: PLC0415

        irl_figure(result, out / "irl.png")
    print(format_fit(result))
    print(f"wrote {out}/: irl.json irl.png")
    return 0


def run_synth(args) -> int:
    from tools.experiments import irl  # noqa: PLC0415
    from tools.experiments.io import prepare_out_dir  # noqa: PLC0415
    from tools.experiments.trajectories import write_trajectories  # noqa: PLC0415

    cfg = dataclass_from_args(irl.SynthConfig, args)
    model_cfg = _model_config(args, object_field_deg=cfg.object_field_deg)
    out = Path(args.out)
    if out.suffix != ".parquet":
        raise UserError(f"--out {str(out)!r}: must be a .parquet file")
    if out.is_dir():
        raise UserError(f"--out {str(out)!r}: is a folder")
    if out.exists() and not args.force:
        raise UserError(f"--out {str(out)!r}: already exists; choose another file or pass --force")
    irl.load_layout_config(cfg.scene)
    prepare_out_dir(out.parent)
    models = _models(cfg.scene, model_cfg)
    with _bar("synthetic walkers", cfg.episodes, "ep") as bar:
        columns = irl.synth_episodes(cfg, models, progress=bar.update)
    meta = {"source": "synth", "config": dataclasses.asdict(cfg), "scene": cfg.scene,
            "model": dataclasses.asdict(model_cfg),
            "truth": {"weights": cfg.weight_values, "discounts": cfg.discount_values, "tau": cfg.tau}}
    write_trajectories(out, columns, meta)
    print(format_synth(columns))
    print(f"wrote {out}")
    print(next_commands([(command("irl", out, "--out", out.with_suffix("")),
                          "fit each module's reward weight and discount to these walkers")]))
    return 0


def run_study(args) -> int:
    from modules.irl.fit import FitConfig  # noqa: PLC0415
    from tools.experiments import io as wio  # noqa: PLC0415
    from tools.experiments import irl  # noqa: PLC0415

    cfg = dataclass_from_args(irl.StudyConfig, args)
    fit_cfg = dataclass_from_args(FitConfig, args, seed=cfg.seed)
    irl.load_layout_config(cfg.scene)
    model_cfg = _model_config(args)
    with wio.open_run_dir(args.out, force=args.force, outputs=STUDY_OUTPUTS) as run_dir:
        out = run_dir.path
        models = _models(cfg.scene, model_cfg)
        with _bar("recovery study", cfg.draws * len(cfg.episodes), "fit") as bar:
            study = irl.recovery_study(cfg, models, fit_cfg, progress=lambda: bar.update())
        study["model"] = dataclasses.asdict(model_cfg)
        wio.write_json(out / "study.json", study)
        from tools.figures.irl import recovery_figure  # noqa: PLC0415

        recovery_figure(study, out / "recovery.png")
    print(format_study(study))
    print(f"wrote {out}/: study.json recovery.png")
    return 0


def _ci(ci) -> str:
    return f"[{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "—"


def format_fit(result: dict) -> str:
    key = "truth" if result.get("truth") else "configured"
    truth = (result.get(key) or {}).get("estimates", {})
    word = "true" if key == "truth" else "configured"
    rows = [f"{result['n_episodes']} episodes, {result['n_steps']} steps; log L = "
            f"{result['log_likelihood']:.1f} (uniform choice {result['log_likelihood_uniform']:.1f}); "
            f"temperature {result['temperature']:.4g} {_ci(result['temperature_ci95'])}",
            f"{'module':>9}  {'weight':>7} {'95% CI':>17}  {'discount':>8} {'95% CI':>17}"
            + (f"  {word} weight  {word} discount" if truth else "")]
    for m, e in result["estimates"].items():
        row = (f"{m:>9}  {e['weight']:7.3f} {_ci(e['weight_ci95']):>17}  {e['discount']:8.3f} "
               f"{_ci(e['discount_ci95']):>17}")
        if m in truth:
            row += f"  {truth[m]['weight']:11.3f}  {truth[m]['discount']:13.3f}"
        rows.append(row)
    for pair, r in result["ratios"].items():
        ref = f" ({word} {r[key]:.3g})" if r.get(key) is not None else ""
        rows.append(f"weight ratio {pair}: {r['estimate']:.3g} {_ci(r['ci95'])}{ref}")
    rows.append("weights are normalised to sum to the number of modules fitted")
    return "\n".join(rows)


def format_synth(columns: dict) -> str:
    import numpy as np  # noqa: PLC0415

    from modules.constants import MODULES  # noqa: PLC0415

    n_ep = len(np.unique(columns["episode"]))
    parts = []
    for m in MODULES:
        on = columns[f"active_{m}"]
        eps = len(np.unique(columns["episode"][on])) or 1
        parts.append(f"{m} reward {columns[f'reward_{m}'][on].sum() / eps:.2f}/episode active")
    return f"{n_ep} episodes, {len(columns['action'])} steps; " + "; ".join(parts)


def format_study(study: dict) -> str:
    rows = [f"{'episodes':>8}  {'weight rel. error median / max':>31}  "
            f"{'discount abs. error median / max':>33}  draws within 10 % / 0.05"]
    n_draws = len(study["draws"])
    for n, s in study["summary"].items():
        rows.append(f"{n:>8}  {s['weight_relative_median']:14.3f} / {s['weight_relative_max']:<14.3f}  "
                    f"{s['discount_absolute_median']:15.3f} / {s['discount_absolute_max']:<15.3f}  "
                    f"{s['draws_within_10pct_and_0.05']} of {n_draws}")
    return "\n".join(rows)
