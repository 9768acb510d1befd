"""Trajectory files for modular inverse RL (``walter irl``): schema, writing, validation.

Trajectory file (Parquet, one row per decision step, the state the action was chosen in):

=====================  ========  ==========================================================
column                 type      meaning
=====================  ========  ==========================================================
``episode``            int64     episode id (required; the bootstrap resamples episodes)
``action``             int64     chosen heading change, index 0..4 into ACTIONS_DEG
                                 (-15, -7.5, 0, 7.5, 15 degrees; required)
``state_<module>``     int64     module state 0..440 (``modules.discretize``: distance bin
                                 × 21 + angle bin; walkway offset bin × 21 + heading bin);
                                 at least one module; null allowed where not active
``active_<module>``    bool      module active at this step (optional: default = state
                                 not null)
``step``               int64     step within the episode (optional)
``litter_distance_m``, ``litter_angle_rad``, ``obstacle_distance_m``,
``obstacle_angle_rad``, ``walkway_offset_m``, ``walkway_heading_rad``  float64, optional:
                                 the continuous state before discretising
``x_m``, ``y_m``, ``heading_rad``  float64, optional: world pose of the avatar root
``reward_<module>``    float64   optional: that module's reward on this step (evaluation)
=====================  ========  ==========================================================

``<module>`` is litter, obstacle or walkway. File metadata key ``walter`` (JSON, optional)
holds ``source``, the ``scene``, the ``model`` config used and, for synthetic walkers, the
``truth`` (weights, discounts, tau). Any other column is ignored.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from modules.constants import MODULES, N_ACTIONS, N_STATES
from modules.errors import UserError
from modules.irl.likelihood import Steps

SCHEMA_VERSION = 1
META_KEY = b"walter"
TRAJECTORY_FILE = "trajectories.parquet"
CONTINUOUS = {"litter": ("litter_distance_m", "litter_angle_rad"),
              "obstacle": ("obstacle_distance_m", "obstacle_angle_rad"),
              "walkway": ("walkway_offset_m", "walkway_heading_rad")}


def write_trajectories(path, columns: dict, meta: dict) -> None:
    """Write trajectory ``columns`` ({name: array}) and ``meta`` to Parquet, atomically."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    from tools.experiments.io import atomic_path  # noqa: PLC0415

    table = pa.table({k: np.asarray(v) for k, v in columns.items()})
    table = table.replace_schema_metadata({META_KEY: json.dumps({"schema": SCHEMA_VERSION, **meta})})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectories:
    """A validated trajectory file: the fit's ``Steps`` over the modules it contains."""

    modules: tuple[str, ...]
    """modules active at some step (the columns of ``steps.states``)"""
    steps: Steps
    meta: dict
    path: Path


def resolve_trajectory_path(source) -> Path:
    """A Parquet file, or ``RUN_DIR/trajectories.parquet`` for a folder."""
    path = Path(source)
    if path.is_dir():
        path = path / TRAJECTORY_FILE
        if not path.exists():
            raise UserError(f"{str(source)!r}: a folder without {TRAJECTORY_FILE} (write one with "
                            "walter train --trajectories or walter irl synth)")
    elif not path.exists():
        raise UserError(f"{str(source)!r}: no such file or folder")
    return path


def read_trajectories(source) -> Trajectories:
    """Read and validate a trajectory file (module docstring); ``UserError`` naming the
    file, the column and what is allowed on any problem."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    path = resolve_trajectory_path(source)
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise UserError(f"{str(path)!r}: not a readable Parquet file ({' '.join(str(exc).split())[:120]})") from None
    names = set(table.column_names)
    where = f"{str(path)!r}"
    for prefix in ("state_", "active_"):
        unknown = sorted(n for n in names if n.startswith(prefix) and n[len(prefix):] not in MODULES)
        if unknown:
            raise UserError(f"{where}: unknown column {unknown[0]!r}; module columns are "
                            f"{', '.join(prefix + m for m in MODULES)}")
    missing = [c for c in ("episode", "action") if c not in names]
    if missing:
        raise UserError(f"{where}: missing column {missing[0]!r} (required: episode, action, and "
                        f"state_<module> for at least one of {', '.join(MODULES)})")
    present = [m for m in MODULES if f"state_{m}" in names]
    if not present:
        raise UserError(f"{where}: no state column (need state_<module> for at least one of "
                        f"{', '.join(MODULES)})")
    if table.num_rows == 0:
        raise UserError(f"{where}: empty (0 rows)")
    episode = _int_column(table, "episode", where)
    action = _int_column(table, "action", where)
    _check_range(action, "action", 0, N_ACTIONS - 1, where, np.ones(len(action), bool))
    states, used = [], []
    for m in present:
        column = _module_states(table, m, where)
        if (column >= 0).any():
            states.append(column)
            used.append(m)
    if not used:
        raise UserError(f"{where}: no module is active at any step")
    meta = {}
    raw = (table.schema.metadata or {}).get(META_KEY)
    if raw:
        try:
            meta = json.loads(raw)
        except ValueError:
            raise UserError(f"{where}: metadata key 'walter' is not JSON") from None
    steps = Steps(states=np.stack(states, axis=1), actions=action.astype(np.int64),
                  episodes=episode.astype(np.int64))
    return Trajectories(modules=tuple(used), steps=steps, meta=meta, path=path)


def select_episodes(traj: Trajectories, first: int) -> Trajectories:
    """The steps of the episodes with id >= ``first`` (``UserError`` when none is left)."""
    keep = traj.steps.episodes >= first
    if not keep.any():
        raise UserError(f"--episodes-from {first}: {str(traj.path)!r} has no episode with id >= "
                        f"{first} (largest {int(traj.steps.episodes.max())})")
    steps = traj.steps.take(keep)
    used = [i for i in range(len(traj.modules)) if (steps.states[:, i] >= 0).any()]
    steps = Steps(states=steps.states[:, used], actions=steps.actions, episodes=steps.episodes)
    return dataclasses.replace(traj, modules=tuple(traj.modules[i] for i in used), steps=steps)


def _module_states(table, m: str, where: str) -> np.ndarray:
    """(T,) int64 state of module ``m`` where active, -1 elsewhere (validated)."""
    import pyarrow as pa  # noqa: PLC0415

    state = table.column(f"state_{m}")
    known = ~np.asarray(state.is_null().to_numpy(zero_copy_only=False), bool)
    if f"active_{m}" in table.column_names:
        act = table.column(f"active_{m}")
        if act.null_count or not pa.types.is_boolean(act.type):
            raise UserError(f"{where}: column 'active_{m}' must be boolean without nulls")
        act = np.asarray(act.to_numpy(zero_copy_only=False), bool)
    else:
        act = known
    if (act & ~known).any():
        row = int(np.flatnonzero(act & ~known)[0])
        raise UserError(f"{where}: column 'state_{m}' is null at row {row} where {m} is active")
    if not act.any():
        return np.full(len(act), -1, np.int64)
    values = np.asarray(state.fill_null(-1).to_numpy(zero_copy_only=False))
    if not np.issubdtype(values.dtype, np.integer):
        raise UserError(f"{where}: column 'state_{m}' must be integers (got {state.type})")
    _check_range(values, f"state_{m}", 0, N_STATES - 1, where, act)
    return np.where(act, values, -1).astype(np.int64)


def _int_column(table, name: str, where: str) -> np.ndarray:
    import pyarrow as pa  # noqa: PLC0415

    col = table.column(name)
    if col.null_count:
        raise UserError(f"{where}: column {name!r} has {col.null_count} null value(s)")
    if not pa.types.is_integer(col.type):
        raise UserError(f"{where}: column {name!r} must be integers (got {col.type})")
    return np.asarray(col.to_numpy(zero_copy_only=False))


def _check_range(values, name, lo, hi, where, mask) -> None:
    bad = mask & ((values < lo) | (values > hi))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise UserError(f"{where}: column {name!r} = {int(values[row])} at row {row} "
                        f"({int(bad.sum())} value(s) out of range): must be in {lo}..{hi}")


class TrajectoryWriter:
    """Collects the steps of a ``walter train`` run (``StepRecord``s) and writes
    ``out/trajectories.parquet`` atomically on :meth:`close`.

    Only whole episodes are written: ``close(next_episode)`` keeps the episodes before it
    (an interrupted episode is replayed on resume). With ``resume`` the rows of the
    episodes already in the file are kept.
    """

    def __init__(self, out, meta: dict, *, resume: bool = False) -> None:
        self.path = Path(out) / TRAJECTORY_FILE
        self.meta = meta
        self.rows: dict[str, list] = {k: [] for k in self._keys()}
        if resume and self.path.exists():
            import pyarrow.parquet as pq  # noqa: PLC0415

            old = pq.read_table(self.path).to_pydict()
            for k in self.rows:
                self.rows[k] = list(old.get(k, [None] * len(old["episode"])))

    @staticmethod
    def _keys() -> list[str]:
        return (["episode", "step", "action", "heading_change_deg"]
                + [f"{p}_{m}" for p in ("active", "state", "reward") for m in MODULES])

    def add(self, record) -> None:
        """Append one ``tools.experiments.episode.StepRecord`` (its states are the active
        modules' states the action was chosen in)."""
        row = {"episode": record.episode, "step": record.t, "action": record.action,
               "heading_change_deg": record.heading_change_deg}
        for m in MODULES:
            row[f"active_{m}"] = m in record.states
            row[f"state_{m}"] = record.states.get(m)
            row[f"reward_{m}"] = record.individual.get(m)
        for k, v in row.items():
            self.rows[k].append(v)

    def close(self, next_episode: int) -> None:
        """Write the steps of episodes < ``next_episode`` (atomically)."""
        import pyarrow as pa  # noqa: PLC0415
        import pyarrow.parquet as pq  # noqa: PLC0415

        from tools.experiments.io import atomic_path  # noqa: PLC0415

        keep = [i for i, e in enumerate(self.rows["episode"]) if e < next_episode]
        types = {"episode": pa.int64(), "step": pa.int64(), "action": pa.int64(),
                 "heading_change_deg": pa.float64(),
                 **{f"active_{m}": pa.bool_() for m in MODULES},
                 **{f"state_{m}": pa.int64() for m in MODULES},
                 **{f"reward_{m}": pa.float64() for m in MODULES}}
        table = pa.table({k: pa.array([self.rows[k][i] for i in keep], type=types[k])
                          for k in self.rows})
        table = table.replace_schema_metadata(
            {META_KEY: json.dumps({"schema": SCHEMA_VERSION, **self.meta})})
        with atomic_path(self.path) as tmp:
            pq.write_table(table, tmp)


def train_writer(out, cfg, config: dict, *, resume: bool = False) -> TrajectoryWriter:
    """The writer of a ``walter train --trajectories`` run (``cfg`` its ``TrainConfig``,
    ``config`` its config.json dict): the metadata name the scene, the nearest-object
    field of the module models and the configured rewards and discount."""
    meta = {"source": "train", "scene": cfg.scene, "config": config,
            "model": {"object_field_deg": cfg.object_field_deg},
            "configured": {"weights": cfg.reward_values,
                           "discounts": {m: cfg.gamma for m in MODULES}}}
    return TrajectoryWriter(out, meta, resume=resume)
