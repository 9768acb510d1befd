"""The walkway world of ``walter irl``: transitions and synthetic walkers from the fast path.

Everything here steps ``scenes.kinematic.KinematicWalkway`` — the MuJoCo-free world that
``walter train`` runs on (root motion ``avatar.kinematics``, layouts ``scenes.fastlayout``,
ground truth ``scenes.layout``: exact on arcs, props as the discs of their templates) — so
the module models and the synthetic walkers live in the same world as training:

* ``sample_transitions`` / ``estimate_models``: ``layouts`` sidewalks drawn from the
  scene, ``poses_per_layout`` avatar poses scattered over each (along the walkway
  uniformly, lateral offset uniform in ±``offset_range_m`` from the centre line — its arcs
  included —, heading uniform over the circle relative to the walkway's local direction),
  every one of the 5 actions taken once from every pose (with its own heading noise), all
  litter present at the pose; the transitions of all three modules' states and their unit
  rewards (litter: objects picked up; obstacle: 1 for a step without a hit; walkway: 1 for
  a step ending on it) are counted by ``modules.irl.model.TransitionCounts``;
* ``walk``: B synthetic walkers in lock step, each choosing by the softmax of Eq. 9 over
  the active modules' Q in the discretised ground truth.

Silent; pure numpy (no MuJoCo).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from avatar.kinematics import AvatarConfig
from modules.arbitration import sample_actions, softmax_probs
from modules.constants import MODULES, N_ACTIONS
from modules.discretize import object_state, walkway_state
from modules.errors import UserError
from modules.irl.model import ModuleModel, TransitionCounts
from scenes import fastlayout
from scenes.kinematic import KinematicWalkway, UnsupportedProp
from scenes.task_config import TaskConfig
from scenes.layout import point_at


@dataclasses.dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """How the module models are estimated."""

    layouts: int = 100
    """sidewalk layouts drawn from the scene"""
    poses_per_layout: int = 1000
    """avatar poses scattered over each layout (each takes all 5 actions)"""
    offset_range_m: float = 5.0
    """poses lie within this lateral distance of the centre line, metres"""
    object_field_deg: float = 180.0
    """the nearest litter / obstacle is sought within this angle of the heading (the task's
    ``object_field_deg``; 180 = anywhere)"""
    seed: int = 0
    """seed of the layouts, poses and heading noise"""

    def __post_init__(self) -> None:
        for name in ("layouts", "poses_per_layout"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be an integer >= 1")
        if not (math.isfinite(self.offset_range_m) and self.offset_range_m > 0):
            raise ValueError(f"offset_range_m={self.offset_range_m!r}: must be a number > 0")
        if not 0 < self.object_field_deg <= 180:
            raise ValueError(f"object_field_deg={self.object_field_deg!r}: must be in (0, 180]")


def scene_spec(scene: str):
    """The ``scenes.spec.SceneSpec`` of a preset name or TOML path whose props the
    MuJoCo-free world can simulate (``UserError`` otherwise)."""
    from scenes.kinematic import support_reason  # noqa: PLC0415
    from scenes.spec import load_spec  # noqa: PLC0415

    try:
        spec = load_spec(scene)
    except UserError:
        raise
    except (ValueError, OSError) as exc:
        raise UserError(f"scene={scene!r}: {exc}") from None
    reason = support_reason(spec)
    if reason is not None:
        raise UserError(f"scene={scene!r}: its props cannot be simulated without MuJoCo "
                        f"({reason}); walter irl needs vertical cylinders / spheres")
    return spec


def make_world(spec, object_field_deg: float = 180.0,
               avatar_config: AvatarConfig = AvatarConfig()) -> KinematicWalkway:
    """A ``KinematicWalkway`` of ``spec`` paying unit rewards."""
    try:
        return KinematicWalkway(spec, TaskConfig(litter_reward=1.0, obstacle_reward=1.0,
                                                 walkway_reward=1.0,
                                                 object_field_deg=object_field_deg),
                                avatar_config)
    except UnsupportedProp as exc:
        raise UserError(f"scene props: {exc}") from None


def states_of(truth: np.ndarray) -> np.ndarray:
    """(B, 3) int64 discretised states 0..440 (``modules.discretize``) of the world's
    ground truth (B, 3, 2) in MODULES order."""
    out = np.empty(truth.shape[:2], np.int64)
    for i, m in enumerate(MODULES):
        fn = walkway_state if m == "walkway" else object_state
        out[:, i] = fn(truth[:, i, 0], truth[:, i, 1])
    return out


def sample_poses(layouts, cfg: ModelConfig, rng: np.random.Generator, length_m: float):
    """(B, K, 2) positions and (B, K) headings scattered over B layouts (module docstring),
    K = ``cfg.poses_per_layout``."""
    k = cfg.poses_per_layout
    xy, heading = [], []
    for lay in layouts:
        along = rng.uniform(0.0, length_m, k)
        offset = rng.uniform(-cfg.offset_range_m, cfg.offset_range_m, k)
        p, tangent = point_at(lay.centerline, along, offset, lay.curvature)
        xy.append(p)
        heading.append(tangent + rng.uniform(-math.pi, math.pi, k))
    return np.stack(xy), np.stack(heading)


def sample_transitions(world: KinematicWalkway, layouts, cfg: ModelConfig,
                       rng: np.random.Generator, counts: TransitionCounts) -> None:
    """Add the transitions of every action from ``sample_poses`` of ``layouts`` to
    ``counts`` (draws: the poses, then (5, B, K) heading noises, from ``rng``)."""
    xy, heading = sample_poses(layouts, cfg, rng, world.spec.layout.length_m)
    sigma = math.sqrt(world.avatar_config.heading_noise_var_deg2)
    noise = rng.normal(0.0, sigma, (N_ACTIONS,) + heading.shape)
    runs = [lay for lay in layouts for _ in range(cfg.poses_per_layout)]
    world.start(runs, [MODULES] * len(runs))
    xy, heading = xy.reshape(-1, 2), heading.reshape(-1)
    world.set_pose(xy, heading)
    s0 = states_of(world.truth())
    for a in range(N_ACTIONS):
        world.set_pose(xy, heading)
        out = world.step(np.full(len(runs), a), noise[a].reshape(-1))
        s1 = states_of(world.truth())
        for i, m in enumerate(MODULES):
            counts.add(m, s0[:, i], np.full(len(runs), a), s1[:, i], out.rewards[:, i])


def estimate_models(spec, cfg: ModelConfig = ModelConfig(),
                    avatar_config: AvatarConfig = AvatarConfig(), *, chunk_layouts: int = 5,
                    progress=None) -> dict[str, ModuleModel]:
    """module -> its ``ModuleModel`` in the scene ``spec`` (module docstring). Same config →
    the same models. ``progress(n)`` is called with the number of layouts done."""
    rng = np.random.default_rng(cfg.seed)
    world = make_world(spec, cfg.object_field_deg, avatar_config)
    counts = TransitionCounts()
    for start in range(0, cfg.layouts, chunk_layouts):
        layouts = [fastlayout.generate_layout(spec.layout, rng)
                   for _ in range(min(chunk_layouts, cfg.layouts - start))]
        sample_transitions(world, layouts, cfg, rng, counts)
        if progress is not None:
            progress(len(layouts))
    return counts.models()


def walk(world: KinematicWalkway, layouts, active, uniforms, noise_deg, q: dict, tau: float,
         weights: dict, continuous: dict) -> dict:
    """Columns of B lock-step synthetic walkers, rows episode-major (B · T).

    ``layouts``: B layouts; ``active`` (B, M) bool; ``uniforms`` (B, T) the action draws;
    ``noise_deg`` (B, T) heading noise; ``q``: module -> (S, A) the walker's weighted Q;
    ``weights``: module -> reward weight (rewards are recorded as weight × unit reward);
    ``continuous``: module -> the two ground-truth column names.
    """
    b, t_max = len(layouts), uniforms.shape[1]
    world.start(layouts, [tuple(m for m, on in zip(MODULES, row) if on) for row in active])
    rec: dict[str, np.ndarray] = {}

    def put(name, t, value, dtype=float):
        rec.setdefault(name, np.empty((b, t_max), dtype))[:, t] = value

    for t in range(t_max):
        truth = world.truth()
        st = states_of(truth)
        q_sum = sum(np.where(active[:, i, None], q[m][st[:, i]], 0.0) for i, m in enumerate(MODULES))
        action = sample_actions(softmax_probs(q_sum, tau), uniforms[:, t])
        for i, m in enumerate(MODULES):
            put(f"active_{m}", t, active[:, i], bool)
            put(f"state_{m}", t, st[:, i], np.int64)
            for j, col in enumerate(continuous[m]):
                put(col, t, truth[:, i, j])
        put("step", t, t, np.int64)
        put("action", t, action, np.int64)
        put("x_m", t, world.xy[:, 0])
        put("y_m", t, world.xy[:, 1])
        put("heading_rad", t, world.heading)
        out = world.step(action, noise_deg[:, t])
        for i, m in enumerate(MODULES):
            put(f"reward_{m}", t, weights[m] * out.rewards[:, i])
    return {k: v.reshape(-1) for k, v in rec.items()}
