"""Walter's default Rerun layout, built once and saved into every recording.

Left: the 3-D world (scene, avatar, gaze ray, the eye's image in its frustum) above the
egocentric image. Right: time series (reward, episode metrics, curves) above a tabbed
module panel (Q-values, reward estimates, beliefs per module) and the config.
"""
from __future__ import annotations

import rerun.blueprint as rrb

MODULE_NAMES = ("litter", "obstacle", "walkway")


def _module_panel(module_names: tuple[str, ...]) -> rrb.Tabs:
    tabs = []
    for name in module_names:
        tabs.append(rrb.Vertical(
            rrb.BarChartView(origin=f"modules/{name}/q_bars", name=f"{name}: Q(s, ·)"),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin=f"modules/{name}", name=f"{name}: state", contents=[
                    f"+ $origin/**", "- $origin/q_bars", "- $origin/q_values", "- $origin/state_index"]),
                rrb.Spatial2DView(origin=f"modules/{name}/belief", name=f"{name}: belief")),
            name=name))
    tabs.append(rrb.TextDocumentView(origin="config", name="config"))
    return rrb.Tabs(*tabs, name="modules")


def default_blueprint(module_names: tuple[str, ...] = MODULE_NAMES, *, follow: bool = False,
                      eye: tuple | None = None, compact: bool = False) -> rrb.Blueprint:
    """The default layout: 3-D view, egocentric view, time series, module panel.

    ``follow``: the time cursor follows the newest data (else it starts paused).
    ``eye``: (position (3,), look_target (3,)) of the 3-D view's camera, world frame.
    ``compact``: collapse the time panel to its play bar (for screenshots).
    """
    eye_controls = None if eye is None else rrb.EyeControls3D(
        kind="Orbital", position=eye[0], look_target=eye[1], eye_up=(0, 0, 1))
    left = rrb.Vertical(
        rrb.Spatial3DView(origin="world", name="world", eye_controls=eye_controls),
        rrb.Spatial2DView(origin="world/avatar/head/eye", name="egocentric"),
        row_shares=[3, 2])
    right = rrb.Vertical(
        rrb.Tabs(
            rrb.TimeSeriesView(origin="reward", name="reward"),
            rrb.TimeSeriesView(origin="episode", name="episode metrics"),
            rrb.TimeSeriesView(origin="/", name="all series", contents=[
                "+ /**", "- world/**", "- modules/**"]),
            rrb.TimeSeriesView(origin="action", name="action")),
        _module_panel(module_names),
        row_shares=[1, 1])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[3, 2]),
        rrb.TimePanel(timeline="step", play_state="following" if follow else "paused",
                      state="collapsed" if compact else None),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))
