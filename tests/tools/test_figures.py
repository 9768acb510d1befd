"""Figure helpers: whiskers cut to the quantity's range, fan tick labels in real units,
task sets, the fig9 grid."""
import numpy as np
import pytest

from modules.discretize import distance_edges
from tools.figures.common import clipped_yerr, plt
from tools.figures.walkway import TASK_SET_COLORS, state_map, task_set


def test_clipped_yerr_cuts_to_the_range():
    # mean 0.5 +- 1.0 on a count: lower whisker stops at 0; fraction 0.9 +- 0.2: top at 1
    err = clipped_yerr([0.5, 0.9, 0.3], [1.0, 0.2, float("nan")], 0.0, 1.0)
    np.testing.assert_allclose(err, [[0.5, 0.2, 0.0], [0.5, 0.1, 0.0]])
    np.testing.assert_allclose(clipped_yerr([2.0], [0.5]), [[0.5], [0.5]])   # unbounded


def _texts(ax):
    return {t.get_text() for t in ax.texts}


def test_fan_is_labelled_in_metres_and_degrees():
    fig, ax = plt.subplots()
    state_map(ax, "litter", np.arange(441.0))
    labels = _texts(ax)
    d = distance_edges()
    assert {"0", f"{d[5]:.2g}", f"{d[10]:.2g}", f"{d[15]:.2g}", "20 m"} <= labels
    assert {"+50°", "+25°", "0°", "-25°", "-50°"} <= labels
    assert not ax.axison
    plt.close(fig)


def test_walkway_map_ticks_in_degrees_and_metres():
    fig, ax = plt.subplots()
    state_map(ax, "walkway", np.arange(441.0))
    assert [t.get_text() for t in ax.get_xticklabels()] == ["-180°", "-90°", "0°", "+90°", "+180°"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["-2", "-1", "0", "+1", "+2"]
    plt.close(fig)


@pytest.mark.parametrize("active, name", [
    (["walkway", "litter"], "litter+walkway"),
    (["obstacle", "walkway", "litter"], "litter+obstacle+walkway"),
])
def test_task_set_names_follow_module_order(active, name):
    assert task_set({"active": active}) == name and name in TASK_SET_COLORS


def test_the_paired_panel_says_so_when_one_scheduler_ran():
    from tools.figures.gaze import _paired_panel  # noqa: PLC0415

    metric = {"mean": 1.8, "ci95": 0.01}
    one = {"results": {"1": {"uncertainty": {"reward_per_step": metric}}}, "swept": "growth"}
    fig, ax = plt.subplots()
    _paired_panel(ax, one)
    assert any("no pairs" in t.get_text() for t in ax.texts) and not ax.patches
    two = {"results": {"1": {"uncertainty": {"reward_per_step": metric},
                             "round-robin": {"reward_per_step": metric,
                                             "uncertainty_minus_this_reward_per_step": metric}}},
           "swept": "growth"}
    fig, ax = plt.subplots()
    _paired_panel(ax, two)
    assert not ax.texts and len(ax.patches) == 1   # one bar: U - RR at level 1
    plt.close("all")
