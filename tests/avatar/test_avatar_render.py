"""Real EGL renders of the avatar's cameras: gaze pointing, body hidden, depth, figures."""
import math

import mujoco
import numpy as np
import pytest

from avatar import camera as cam
from avatar.floor_scene import build_floor_physics
from avatar.walker import Avatar, AvatarConfig

pytestmark = pytest.mark.render


def _scene(n_props=12, config=AvatarConfig(), marker_xyz=None):
    """Floor + props (+ an optional small red marker sphere), avatar walked 3 steps."""
    avatar = Avatar(config)
    physics = build_floor_physics(avatar, n_props=n_props, rng=np.random.default_rng(5),
                                  length_m=12.0, half_width_m=2.0)
    if marker_xyz is not None:  # rebuild with a marker body; the walker is already attached
        avatar = Avatar(config)
        physics = _with_marker(avatar, marker_xyz)
    avatar.reset(physics, xy=np.zeros(2), heading_rad=0.2)
    rng = np.random.default_rng(0)
    for _ in range(3):
        avatar.step(physics, 0.0, rng)
    return avatar, physics


def _with_marker(avatar, marker_xyz):
    from dm_control import mjcf
    from dm_control.locomotion.arenas import floors
    arena = floors.Floor(size=(20.0, 20.0))
    body = arena.mjcf_model.worldbody.add("body", name="marker", pos=marker_xyz)
    body.add("geom", name="marker", type="sphere", size=(0.08,), rgba=(1, 0, 0, 1),
             contype=0, conaffinity=0)
    arena.add_free_entity(avatar.walker)
    cam.apply_fast_render_settings(arena.mjcf_model)
    return mjcf.Physics.from_mjcf_model(arena.mjcf_model)


def _walker_pixels(seg, avatar, physics):
    is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    return int(np.sum(is_geom & np.isin(seg[..., 0], avatar.geom_ids(physics))))


def test_ego_render_shows_the_world_not_black():
    avatar, physics = _scene()
    ego = cam.EgoCamera(physics, avatar, width=128, height=96)
    rgb = ego.render()
    assert rgb.shape == (96, 128, 3) and rgb.dtype == np.uint8
    assert rgb.mean() > 20 and rgb.std() > 10
    # Looking down 20 deg: ground at the bottom, sky at the top, in different colours.
    bottom, top = rgb[70:].reshape(-1, 3).mean(0), rgb[:8].reshape(-1, 3).mean(0)
    assert np.abs(bottom - top).max() > 30
    ego.close()


@pytest.mark.parametrize("offset", [(3.0, 0.8, 0.25), (2.0, -1.5, 0.0), (6.0, 0.0, 1.5)])
def test_look_at_puts_the_target_at_the_image_centre(offset):
    target = np.array(offset)
    avatar, physics = _scene(marker_xyz=target)
    ego = cam.EgoCamera(physics, avatar, width=128, height=96, segmentation=True)
    avatar.look_at(physics, target)
    np.testing.assert_allclose(ego.project(target), [64.0, 48.0], atol=1e-6)
    seg = ego.render_segmentation()
    marker_id = physics.model.name2id("marker", "geom")
    vs, us = np.nonzero((seg[..., 0] == marker_id) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)))
    assert len(us) > 0, "marker not visible"
    # Pixel (u, v) covers [u, u+1): centroid of pixel centres vs the optical centre.
    assert abs(us.mean() + 0.5 - 64.0) < 2.0 and abs(vs.mean() + 0.5 - 48.0) < 2.0
    # The gaze holds on the point while walking on.
    avatar.step(physics, 7.5, np.random.default_rng(1))
    np.testing.assert_allclose(ego.project(target), [64.0, 48.0], atol=1e-6)
    ego.close()


def test_look_ahead_pitches_the_camera_down():
    config = AvatarConfig(ego_pitch_deg=-25.0)
    avatar, physics = _scene(config=config)
    avatar.look_at(physics, np.array([0.0, 5.0, 3.0]))
    avatar.look_ahead(physics)
    ego = cam.EgoCamera(physics, avatar)
    _, rot = ego.pose_world()
    forward = -rot[:, 2]
    assert math.degrees(math.asin(forward[2])) == pytest.approx(-25.0, abs=1e-6)
    heading = avatar.heading_rad(physics)
    assert math.atan2(forward[1], forward[0]) == pytest.approx(heading, abs=1e-6)
    assert abs(rot[2, 0]) < 1e-9  # camera x axis horizontal: no roll
    ego.close()


def _eye_segmentation(physics, avatar, option, width: int = 160, height: int = 120):
    """(H, W, 2) segmentation from the eye camera's pose with scene option ``option``, for
    the controls: views that EgoCamera, which always hides the walker, cannot give."""
    renderer = mujoco.Renderer(physics.model.ptr, height, width)
    try:
        renderer.update_scene(physics.data.ptr, camera=avatar.camera_id(physics),
                              scene_option=option)
        renderer.enable_segmentation_rendering()
        return renderer.render()
    finally:
        renderer.close()


@pytest.mark.parametrize("look", ["feet", "ahead", "hand"])
def test_ego_view_contains_no_walker_pixels(look):
    avatar, physics = _scene()
    ego = cam.EgoCamera(physics, avatar, width=160, height=120, segmentation=True)
    if look == "feet":
        avatar.look_at(physics, np.append(avatar.xy(physics), 0.0))
    elif look == "hand":
        avatar.look_at(physics, physics.named.data.xpos["walker/rhand"].copy())
    seg = ego.render_segmentation()
    assert _walker_pixels(seg, avatar, physics) == 0
    assert np.any(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))  # the floor is there
    # Control: the same camera without hiding the walker does see the body.
    if look in ("feet", "hand"):
        seen = _eye_segmentation(physics, avatar, cam.scene_option(hide_walker=False))
        assert _walker_pixels(seen, avatar, physics) > 50
    ego.close()


def test_ego_view_contains_no_sites():
    """The walker's grey wrist site is a sphere in site group 0: the eye must not see it."""
    avatar, physics = _scene()
    site = "walker/lwrist"
    avatar.look_at(physics, physics.named.data.site_xpos[site].copy())
    geoms_hidden = cam.scene_option(hide_walker=True)
    geoms_hidden.sitegroup[:] = 1   # the eye view before sites were hidden
    seen = _eye_segmentation(physics, avatar, geoms_hidden)
    assert np.any(seen[..., 1] == int(mujoco.mjtObj.mjOBJ_SITE))   # control
    ego = cam.EgoCamera(physics, avatar, width=160, height=120, segmentation=True)
    seg = ego.render_segmentation()
    ego.close()
    assert not np.any(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_SITE))
    assert np.any(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))


def test_depth_matches_the_ground_distance_along_the_axis():
    avatar, physics = _scene(n_props=0)
    ego = cam.EgoCamera(physics, avatar, width=128, height=96, depth=True)
    depth = ego.render_depth()
    assert depth.shape == (96, 128) and depth.dtype == np.float32
    position, rot = ego.pose_world()
    forward = -rot[:, 2]
    expected = position[2] / -forward[2]  # ray along the optical axis to z = 0
    centre = depth[47:49, 63:65].mean()
    assert centre == pytest.approx(expected, rel=0.02)
    ego.close()


def test_intrinsics_agree_with_projection():
    avatar, physics = _scene()
    ego = cam.EgoCamera(physics, avatar, width=128, height=96)
    k = ego.intrinsics()
    assert (k["width"], k["height"], k["cx"], k["cy"]) == (128, 96, 64.0, 48.0)
    assert k["fovy_deg"] == pytest.approx(80.0)
    position, rot = ego.pose_world()
    # A point on the top edge of the vertical field of view projects to v = 0.
    half = math.radians(k["fovy_deg"]) / 2
    direction = rot @ np.array([0.0, math.sin(half), -math.cos(half)])
    np.testing.assert_allclose(ego.project(position + 5 * direction), [64.0, 0.0], atol=1e-6)
    ego.close()


def test_third_person_shows_the_upright_walker():
    avatar, physics = _scene()
    rgb = cam.render_third_person(physics, avatar, width=160, height=120)
    assert rgb.shape == (120, 160, 3) and rgb.std() > 10
    renderer = mujoco.Renderer(physics.model.ptr, 120, 160)
    renderer.enable_segmentation_rendering()
    seg = cam.render_third_person(physics, avatar, width=160, height=120, renderer=renderer)
    rows = np.nonzero(np.isin(seg[..., 0], avatar.geom_ids(physics))
                      & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)))[0]
    assert len(rows) > 200
    assert np.ptp(rows) > 0.4 * 120  # tall (upright), not lying
    renderer.close()


def test_top_down_orientation():
    avatar, physics = _scene(n_props=0)
    renderer = mujoco.Renderer(physics.model.ptr, 120, 120)
    renderer.enable_segmentation_rendering()
    xy = avatar.xy(physics)
    seg = cam.render_top_down(physics, center_xy=xy + [-2.0, -2.0], extent_m=8.0,
                              width=120, height=120, renderer=renderer)
    vs, us = np.nonzero(np.isin(seg[..., 0], avatar.geom_ids(physics))
                        & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)))
    # The avatar is at +x, +y of the centre: right half, upper half of the image.
    assert us.mean() > 60 and vs.mean() < 60
    renderer.close()
    rgb = cam.render_top_down(physics, center_xy=xy, extent_m=8.0, width=64, height=48)
    assert rgb.shape == (48, 64, 3) and rgb.std() > 5


def test_fast_settings_on_a_compiled_model():
    avatar = Avatar()
    physics = build_floor_physics(avatar, fast_render=False)
    assert physics.model.vis.quality.shadowsize > 0
    cam.apply_fast_render_settings(physics.model)
    q = physics.model.vis.quality
    assert (q.shadowsize, q.offsamples, q.numslices, q.numstacks) == (0, 0, 12, 6)
    assert np.all(physics.model.mat_reflectance == 0) and np.all(physics.model.light_castshadow == 0)
    # The MJCF route (before compiling) gives the same compiled settings.
    fast = build_floor_physics(Avatar(), fast_render=True).model
    assert (fast.vis.quality.shadowsize, fast.vis.quality.offsamples) == (0, 0)
    assert (fast.vis.quality.numslices, fast.vis.quality.numstacks) == (12, 6)
    assert np.all(fast.mat_reflectance == 0) and np.all(fast.light_castshadow == 0)
    with pytest.raises(ValueError, match="model_or_mjcf"):
        cam.apply_fast_render_settings("scene.xml")
