"""A scene's look read from its templates (scenes.appearance, issue 17)."""
import numpy as np
import pytest

from modules.errors import UserError
from scenes.appearance import template_look, vision_config
from scenes.spec import ASSETS_DIR


def test_default_preset_looks_come_from_the_templates():
    walkway = template_look("walkway", ASSETS_DIR / "templates/walkway_segment.xml", "w")
    assert np.allclose(walkway.rgba, (0.62, 0.62, 0.60, 1.0))   # the material's colour
    litter = template_look("litter", ASSETS_DIR / "templates/litter.xml", "l")
    assert np.allclose(litter.rgba, (0.85, 0.10, 0.75, 1.0))
    assert (litter.radius_m, litter.height_m) == pytest.approx((0.2, 0.5))
    cfg = vision_config("default")
    assert (cfg.litter.hue_min, cfg.litter.hue_max) == (142, 166)


def test_geom_rgba_overrides_material_and_size_is_the_shape_top(tmp_path):
    path = tmp_path / "bollard.xml"
    path.write_text("<mujoco><asset><material name='m' rgba='0.1 0.35 0.95 1'/></asset>"
                    "<worldbody><geom name='shape' type='cylinder' size='0.3 0.45' "
                    "pos='0 0 0.45' material='m' rgba='0.5 0.15 0.9 1'/></worldbody></mujoco>")
    look = template_look("obstacle", path, "bollard")
    assert np.allclose(look.rgba, (0.5, 0.15, 0.9, 1.0))
    assert (look.radius_m, look.height_m) == pytest.approx((0.3, 0.9))


def test_translucent_prop_is_refused(tmp_path):
    path = tmp_path / "glass.xml"
    path.write_text("<mujoco><worldbody><geom name='shape' type='cylinder' size='0.2 0.25' "
                    "rgba='0.9 0.1 0.1 0.4'/></worldbody></mujoco>")
    with pytest.raises(UserError, match="alpha"):
        template_look("litter", path, "glass")


def test_episode_runner_perceives_with_the_scenes_classes():
    """Rendered training measures with the classes of its scene, not the defaults."""
    from scenes.task import TaskConfig
    from tools.experiments.episode import EpisodeRunner

    runner = EpisodeRunner("winding", TaskConfig(episode_steps=2))
    try:
        cfg = runner.vision.config
        assert cfg == vision_config("winding")
        assert (cfg.litter.hue_min, cfg.litter.hue_max) == (3, 27)      # orange cans
        assert cfg.litter.radius_m == pytest.approx(0.15) and cfg.obstacle.height_m == pytest.approx(0.9)
    finally:
        runner.close()
