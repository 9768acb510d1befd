"""Rendered perception on a real scene: the eye turns to each module's target and the
visual routine's measurement matches the ground truth."""
import numpy as np
import pytest

from modules.perception.core import Perception, PerceptionConfig

TRUTH_KEY = {"litter": "nearest_litter", "obstacle": "nearest_obstacle", "walkway": "walkway"}


@pytest.mark.render
def test_rendered_fixations_measure_the_truth():
    from avatar.camera import EgoCamera, apply_fast_render_settings
    from scenes import make_env
    from tools.experiments.render import make_render_fn

    env = make_env("default", seed=0)
    env.reset()
    apply_fast_render_settings(env.physics.model)
    ego = EgoCamera(env.physics, env.task.avatar, width=128, height=96)
    try:
        truth = lambda: {m: env.task.ground_truth(env.physics)[k] for m, k in TRUTH_KEY.items()}  # noqa: E731
        p = Perception(PerceptionConfig(mode="rendered", gaze="round-robin"),
                       rng=np.random.default_rng(0))
        p.reset(tuple(TRUTH_KEY), truth())
        render_fn = make_render_fn(env, ego)
        q = {m: np.zeros((441, 5)) for m in TRUTH_KEY}
        for k in range(6):
            t = truth()
            ps = p.step(q, render_fn=render_fn)
            assert ps.fixated == list(TRUTH_KEY)[k % 3]
            assert ps.image.shape == (96, 128, 3) and ps.image.std() > 10  # not a blank frame
            m = ps.measurement
            assert m.seen
            err = np.abs(m.value - t[ps.fixated])
            if ps.fixated == "walkway":
                assert err[0] < 0.2 and err[1] < np.deg2rad(5)
            else:
                assert err[0] < 0.1 * t[ps.fixated][0] + 0.2 and err[1] < np.deg2rad(4)
                # the eye looks at the tracked object: its centre is near the image centre
                uv = ego.project(ps.target_world_xyz if ps.target_world_xyz is not None else
                                 _world(env, ps.target_ground_xyz))
                assert np.hypot(uv[0] - 64, uv[1] - 48) < 6
            env.step(2)
            p.predict_motion(0.0, 1.3 * 0.3)
    finally:
        ego.close()


def _world(env, xyz):
    from modules.frames import ground_to_world
    av = env.task.avatar
    return ground_to_world(xyz, av.xy(env.physics), av.heading_rad(env.physics))
