"""Rendered perception on a real scene: trackers start lost, searches and fixations find
objects inside the foveal window, and what is measured matches an object of the scene."""
import numpy as np
import pytest

from modules.perception.core import Perception, PerceptionConfig
from modules.perception.fovea import angle_from_line_of_sight


@pytest.mark.render
def test_rendered_fixations_measure_objects_inside_the_window():
    from avatar.camera import EgoCamera, apply_fast_render_settings
    from scenes import make_env
    from scenes.layout import egocentric_objects
    from tools.experiments.render import make_render_fn

    env = make_env("default", seed=0)
    env.reset()
    apply_fast_render_settings(env.physics.model)
    ego = EgoCamera(env.physics, env.task.avatar, width=128, height=96)
    try:
        task, av = env.task, env.task.avatar
        cfg = PerceptionConfig(mode="rendered", gaze="round-robin")
        p = Perception(cfg, rng=np.random.default_rng(0))
        p.reset(("litter", "obstacle", "walkway"))
        assert all(t.lost for t in p.trackers.values())  # no truth at the start
        frames = []
        render = make_render_fn(env, ego)

        def render_fn(name, target):
            frame = render(name, target)
            frames.append(frame)
            return frame
        q = {m: np.zeros((441, 5)) for m in ("litter", "obstacle", "walkway")}
        seen = 0
        for k in range(9):
            pose = (av.xy(env.physics), av.heading_rad(env.physics))
            layout = task.arena.layout
            objects = {"litter": egocentric_objects(*pose, layout.litter_xy, task.litter_present),
                       "obstacle": egocentric_objects(*pose, layout.obstacle_xy)}
            ps = p.step(q, render_fn=render_fn)
            assert ps.fixated == ("litter", "obstacle", "walkway")[k % 3]
            assert ps.image.shape == (96, 128, 3) and ps.image.std() > 10
            m = ps.measurement
            if ps.fixated == "walkway":
                gt = task.ground_truth(env.physics)["walkway"]
                assert m.seen and abs(m.value[0] - gt[0]) < 0.2 and abs(m.value[1] - gt[1]) < 0.1
            elif m.seen:
                seen += 1
                err = np.abs(objects[ps.fixated] - m.value)
                i = int(np.argmin(err[:, 0] + 5 * err[:, 1]))
                assert err[i, 0] < 0.1 * objects[ps.fixated][i, 0] + 0.2 and err[i, 1] < np.deg2rad(4)
                _, _, cam_pos, cam_rot = frames[-1]
                axis_point = cam_pos + cam_rot @ np.array([0.0, 0.0, -1.0])
                d, a = objects[ps.fixated][i]
                off = angle_from_line_of_sight(cam_pos, axis_point,
                                               [[d * np.cos(a), d * np.sin(a), 0.25]])[0]
                assert off < np.deg2rad(cfg.fovea_deg) + np.deg2rad(2)  # inside the window
            env.step(2)
            p.predict_motion(0.0, 1.3 * 0.3)
        assert seen >= 3
    finally:
        ego.close()
