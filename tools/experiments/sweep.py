"""``walter sweep``: a grid of runs of one command, one Ray task per cell, aggregated.

    from tools.experiments.sweep import load_sweep, run_sweep
    result = run_sweep(load_sweep("fig8.toml"), "runs/fig8")   # local Ray, one task per core

Output folder ``DIR``:

* ``spec.json`` — the normalised spec (``--resume`` requires the same one);
* ``cells/<name>/`` — each cell's ordinary run folder (``compare``, ``replay``,
  ``eval-gaze --policy`` accept it) plus ``cell.json`` {name, config, status, error,
  metrics, elapsed_s[, samples]}, written by the cell when it ends, and ``error.txt`` (the
  traceback) when it failed;
* ``sweep.json`` — {command, complete, counts, cells: [{name, config, status, error,
  metrics, elapsed_s}], groups: [{label, config, n, cells, metrics: {name: {mean, ci95,
  n}}}]}, rewritten after every cell. A group holds the finished cells whose configs
  differ only in the seed (``CellCommand.seed_keys``); mean and Student-t 95 % CI
  half-width over their runs (``tools.experiments.stats.mean_ci95``; null when
  undefined). A cell that writes several runs (a train cell with ``seeds = "0,1,..."``:
  lock-step ``walter train --seeds``, one ``seed-<s>/`` folder each) has one ``samples``
  entry per run, ``metrics`` is their mean, and each run counts in its group's ``n``.

Ray: without ``address`` a local instance is started inside the call with one CPU per
core, bound to 127.0.0.1, and shut down at the end; with ``address`` (``HOST:PORT`` of a
``ray start --head``) the driver connects to that cluster. Cells then run on its nodes:
they must have walter installed and see DIR at the same path (a shared file system).
A cell that raises is recorded as failed with a one-line error; the others go on.
Ctrl-C (or SIGTERM) cancels the running cells (a train cell writes its checkpoint),
rewrites sweep.json and re-raises ``KeyboardInterrupt``. ``resume=True`` skips finished
cells, continues interrupted train cells from their checkpoint.npz and reruns the
rest, so the final sweep.json equals that of an uninterrupted sweep (timings aside).
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import time
import traceback
from pathlib import Path
from typing import Callable

from modules.errors import UserError
from tools.experiments import io as wio
from tools.experiments.stats import mean_ci95
from tools.experiments.sweep_cells import cell_command
from tools.experiments.sweep_ray import connect, one_line, shutdown
from tools.experiments.sweep_spec import Cell, Sweep, first_difference, load_sweep  # noqa: F401

CELL_JSON = "cell.json"
CANCEL_WAIT_S = 60.0
"""after Ctrl-C: how long running cells get to write their checkpoints"""


# -- one cell (runs in a Ray worker) --------------------------------------------------------
def run_cell(command: str, cell: Cell, cell_dir: str) -> dict:
    """Run one cell into ``cell_dir``; returns (and writes) its cell.json record.

    A train cell with a checkpoint continues from it; any other existing folder is the
    remains of an interrupted attempt and is emptied first (refused, so the cell fails,
    while another live process holds its lock). An exception is recorded
    (status "failed", one-line error, traceback in error.txt); KeyboardInterrupt (Ray's
    cancel) propagates and leaves no cell.json, so the cell counts as interrupted.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    entry, out, start = cell_command(command), Path(cell_dir), time.perf_counter()
    record = {"name": cell.name, "config": cell.config_dict(), "status": "done",
              "error": None, "metrics": {}}
    try:
        resume = entry.resumable and out.is_dir() and any(
            (run / "checkpoint.npz").is_file() for run in entry.runs(out))
        if out.is_dir() and not resume:   # remains of an interrupted attempt (unless in use)
            with wio.open_run_dir(out, force=True, outputs=[
                    p.name for p in out.iterdir() if p.name != wio.LOCK_NAME]):
                pass
        entry.run(cell.config, cell.extras, out, resume)
        samples = [entry.metrics(run) for run in entry.runs(out)]
        record["metrics"] = samples[0] if len(samples) == 1 else _mean_of(samples)
        if len(samples) > 1:
            record["samples"] = samples
    except Exception as exc:  # noqa: BLE001 - a failing cell is data, the sweep goes on
        record.update(status="failed", error=one_line(exc))
        out.mkdir(parents=True, exist_ok=True)
        wio.write_text(out / "error.txt", traceback.format_exc())
    record["elapsed_s"] = round(time.perf_counter() - start, 3)
    wio.write_json(out / CELL_JSON, record)
    return record


def read_cell(cell_dir: Path) -> dict | None:
    """A cell's cell.json, or None if it has none (not run, or interrupted)."""
    try:
        return json.loads((cell_dir / CELL_JSON).read_text())
    except (OSError, ValueError):
        return None


# -- aggregation ----------------------------------------------------------------------------
def samples_of(cell: dict) -> list[dict]:
    """The per-run metrics of a cell record: its ``samples`` (a cell of several seeds, e.g.
    a lock-step train cell) or its one ``metrics``."""
    return cell.get("samples") or [cell.get("metrics", {})]


def _mean_of(samples: list[dict]) -> dict:
    """Per metric, the mean of the samples' finite values (None if there is none)."""
    names = list(dict.fromkeys(n for s in samples for n in s))
    out = {}
    for name in names:
        finite = [s[name] for s in samples if s.get(name) is not None]
        out[name] = sum(finite) / len(finite) if finite else None
    return out


def _strict(x):
    """NaN/inf -> None, recursively (sweep.json is strict JSON)."""
    if isinstance(x, float):
        return x if x == x and abs(x) != float("inf") else None
    if isinstance(x, dict):
        return {k: _strict(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_strict(v) for v in x]
    return x


def aggregate(command: str, cells: list[dict]) -> list[dict]:
    """Groups of the finished ("done") cells whose configs differ only in the seed keys.

    Each group: {label, config (without the seed keys), n, cells, metrics: {name: {mean,
    ci95, n}}}, in order of first appearance; ``label`` names the config keys that vary
    between groups (``learner=variance``) or is "all" for a single group.
    """
    seed_keys = cell_command(command).seed_keys
    groups: dict[str, dict] = {}
    for c in cells:
        if c["status"] != "done":
            continue
        config = {k: v for k, v in c["config"].items() if k not in seed_keys}
        g = groups.setdefault(json.dumps(config, sort_keys=True),
                              {"config": config, "cells": [], "values": {}})
        g["cells"].append(c["name"])
        g["runs"] = g.get("runs", 0) + len(samples_of(c))
        for sample in samples_of(c):
            for name, v in sample.items():
                g["values"].setdefault(name, []).append(v)
    configs = [g["config"] for g in groups.values()]
    varying = [k for k in (configs[0] if configs else {})
               if any(json.dumps(c.get(k)) != json.dumps(configs[0].get(k)) for c in configs)]
    out = []
    for g in groups.values():
        label = ",".join(f"{k}={_label(g['config'].get(k))}" for k in varying) or "all"
        metrics = {}
        for name, values in g["values"].items():
            finite = [v for v in values if v is not None]
            metrics[name] = {**mean_ci95(finite), "n": len(finite)}
        out.append(_strict({"label": label, "config": g["config"], "n": g["runs"],
                            "cells": g["cells"], "metrics": metrics}))
    return out


def _label(v) -> str:
    return "+".join(map(str, v)) if isinstance(v, list) else str(v)


def headline(command: str, result: dict) -> list[str]:
    """The metrics sweep.png and the CLI table show (``CellCommand.headline``)."""
    names = list(dict.fromkeys(n for g in result["groups"] for n in g["metrics"]))
    return cell_command(command).headline(names)


def write_figure(command: str, result: dict, path: Path) -> None:
    """sweep.png of ``result`` (nothing when no cell finished)."""
    if not result["groups"]:
        return
    from tools.figures.sweep import sweep_figure  # noqa: PLC0415  (matplotlib lazily)

    refs = [cell_command(command).references(g["config"]) for g in result["groups"]]
    sweep_figure(result, headline(command, result), path, references=refs)


def sweep_dict(sweep: Sweep, records: dict[str, dict], status: dict[str, str], *,
               elapsed_s: float) -> dict:
    """sweep.json content from the cells' records and statuses (see module docstring)."""
    cells = []
    for cell in sweep.cells:
        r = records.get(cell.name) or {}
        cells.append({"name": cell.name, "config": cell.config_dict(),
                      "status": status[cell.name], "error": r.get("error"),
                      "metrics": r.get("metrics", {}), "elapsed_s": r.get("elapsed_s"),
                      **({"samples": r["samples"]} if r.get("samples") else {})})
    counts = {s: sum(1 for c in cells if c["status"] == s)
              for s in ("done", "failed", "running", "interrupted", "pending")}
    return _strict({"command": sweep.command, "complete": counts["done"] + counts["failed"]
                    == len(cells), "counts": counts, "elapsed_s": round(elapsed_s, 3),
                    "cells": cells, "groups": aggregate(sweep.command, cells)})


# -- the driver -----------------------------------------------------------------------------
@dataclasses.dataclass
class Progress:
    """Counts handed to the ``progress`` callback after every change."""
    total: int
    done: int = 0
    failed: int = 0
    running: int = 0
    skipped: int = 0
    """cells already finished before this invocation (resume)"""


def check_out(sweep: Sweep, out: Path, resume: bool) -> None:
    """Refuse an out folder that is not fresh (or, with resume, not this sweep's)."""
    if resume:
        try:
            saved = json.loads((out / "spec.json").read_text())
        except (OSError, ValueError):
            raise UserError(f"--resume: {str(out)!r} is not a sweep folder (no usable "
                            "spec.json)") from None
        diff = first_difference(saved, sweep.spec)
        if diff:
            raise UserError(f"--resume: the spec differs from the one of {str(out)!r}: {diff}")
    elif wio.check_out_path(out).is_dir() and any(
            p.name != wio.LOCK_NAME for p in out.iterdir()):
        raise UserError(f"--out {str(out)!r}: exists and is not empty; continue that sweep "
                        "with --resume, or choose a new folder")


def run_sweep(sweep: Sweep, out, *, address: str | None = None, resume: bool = False,
              max_parallel: int | None = None,
              progress: Callable[[Progress], None] | None = None) -> dict:
    """Run (or with ``resume`` continue) the sweep into ``out``; returns sweep.json.

    Everything is checked (out folder, max_parallel, the Ray cluster and its CPUs)
    before anything is written.
    """

    out = Path(out)
    if max_parallel is not None and max_parallel < 1:
        raise UserError(f"--max-parallel {max_parallel!r}: must be an integer >= 1")
    check_out(sweep, out, resume)
    connect(address)
    import ray  # noqa: PLC0415
    try:
        cpus = [cell_command(sweep.command).cpus(c.config) for c in sweep.cells]
        total = int(ray.cluster_resources().get("CPU", 0))
        if max(cpus) > total:
            raise UserError(f"a cell needs {max(cpus)} CPUs, the Ray cluster has {total}")
        limit = max_parallel or max(1, total // max(cpus))
        with wio.open_run_dir(out, resume=resume), wio.sigterm_as_interrupt():
            wio.write_json(out / "spec.json", sweep.spec)
            (out / "cells").mkdir(exist_ok=True)
            return _drive(sweep, out, cpus, limit, progress)
    finally:
        shutdown(local=address is None)


def _drive(sweep: Sweep, out: Path, cpus: list[int], limit: int, progress) -> dict:
    import ray  # noqa: PLC0415

    start = time.perf_counter()
    records = {c.name: read_cell(out / "cells" / c.name) for c in sweep.cells}
    status = {n: (r["status"] if r and r.get("status") == "done" else "pending")
              for n, r in records.items()}
    todo = [(c, n) for c, n in zip(sweep.cells, cpus) if status[c.name] == "pending"]
    prog = Progress(total=len(sweep.cells), skipped=len(sweep.cells) - len(todo))
    prog.done = prog.skipped
    remote = ray.remote(max_retries=0)(run_cell)
    inflight: dict = {}

    def write() -> dict:
        result = sweep_dict(sweep, records, status, elapsed_s=time.perf_counter() - start)
        wio.write_json(out / "sweep.json", result)
        return result

    def finish(ref) -> None:
        cell = inflight.pop(ref)
        try:
            records[cell.name] = ray.get(ref)
        except ray.exceptions.RayError as exc:   # the worker died (crash, OOM, cancel)
            records[cell.name] = {"name": cell.name, "status": "failed", "error": one_line(exc)}
        status[cell.name] = records[cell.name]["status"]
        prog.done += status[cell.name] == "done"
        prog.failed += status[cell.name] == "failed"

    write()
    try:
        while todo or inflight:
            while todo and len(inflight) < limit:
                cell, n = todo.pop(0)
                ref = remote.options(num_cpus=n).remote(sweep.command, cell,
                                                        str(out / "cells" / cell.name))
                inflight[ref] = cell
                status[cell.name] = "running"
            prog.running = len(inflight)
            if progress:
                progress(prog)
            ready, _ = ray.wait(list(inflight), num_returns=1, timeout=1.0)
            for ref in ready:
                finish(ref)
                write()
        prog.running = 0
        if progress:
            progress(prog)
        result = write()
        write_figure(sweep.command, result, out / "sweep.png")
        return result
    except KeyboardInterrupt:
        _cancel(inflight, records, status)
        write()
        raise


def _cancel(inflight: dict, records: dict, status: dict) -> None:
    """Cancel the running cells (KeyboardInterrupt inside them: a train cell writes its
    checkpoint), wait for them, and record those that finished meanwhile."""
    import ray  # noqa: PLC0415

    refs = list(inflight)
    for ref in refs:
        with contextlib.suppress(Exception):
            ray.cancel(ref)
    with contextlib.suppress(Exception):
        ray.wait(refs, num_returns=len(refs), timeout=CANCEL_WAIT_S)
    for ref in refs:
        cell = inflight.pop(ref)
        try:
            records[cell.name] = ray.get(ref, timeout=0)
            status[cell.name] = records[cell.name]["status"]
        except Exception:  # noqa: BLE001 - cancelled, or still not finished
            status[cell.name] = "interrupted"
