"""modules.vision.evaluate on synthetic measurements with known answers."""
import numpy as np
import pytest

from modules.vision import Measurement, evaluate, evaluate_arrays


def _m(value):
    return Measurement(value=np.asarray(value, float), covariance=np.eye(2), seen=True)


def test_perfect_estimates_score_one_and_zero_error():
    truth = np.array([[1.0, 0.1], [4.0, -0.3], [12.0, 0.0]])
    out = evaluate({"litter": [_m(t) for t in truth]}, {"litter": truth})["litter"]
    assert out["n"] == 3 and out["detection_rate"] == 1.0
    assert out["bin_exact"] == out["bin_within_1"] == 1.0
    assert out["angle_error_deg_median"] == 0.0 and out["distance_error_rel_p90"] == 0.0
    assert out["bands"]["0-2m"]["n"] == 1 and out["bands"]["10-20m"]["n"] == 1
    assert out["bands"]["20m+"]["n"] == 0 and out["bands"]["20m+"]["bin_exact"] is None


def test_misses_false_positives_and_errors():
    truth = np.array([[5.0, 0.0], [5.0, 0.0], [np.nan, np.nan], [np.nan, np.nan]])
    ms = [_m([5.5, np.deg2rad(2.0)]), Measurement.not_seen(), _m([3.0, 0.0]), Measurement.not_seen()]
    out = evaluate({"obstacle": ms}, {"obstacle": truth})["obstacle"]
    assert out["n"] == 2 and out["detection_rate"] == 0.5
    assert out["n_absent"] == 2 and out["false_positive_rate"] == 0.5
    assert out["bin_within_1"] == 0.5  # the miss counts as wrong
    assert out["angle_error_deg_median"] == pytest.approx(2.0)
    assert out["distance_error_m_median"] == pytest.approx(0.5)
    assert out["distance_error_rel_median"] == pytest.approx(0.1)


def test_walkway_heading_error_and_bins_are_circular():
    truth = np.array([[0.0, np.deg2rad(179.0)]])
    est = np.array([[0.05, np.deg2rad(-179.0)]])
    out = evaluate_arrays("walkway", est, [True], truth)
    assert out["heading_error_deg_median"] == pytest.approx(2.0)
    assert out["offset_error_m_median"] == pytest.approx(0.05)
    assert out["bin_within_1"] == 1.0  # bins 20 and 0 are neighbours
    assert set(out["bands"]) == {"0-0.5m", "0.5-1m", "1-2m", "2m+"}


def test_length_mismatch_is_an_error():
    with pytest.raises(ValueError, match="lengths"):
        evaluate_arrays("litter", np.zeros((2, 2)), [True], np.zeros((2, 2)))


def test_covariance_consistency_z():
    truth = np.array([[5.0, 0.0], [5.0, 0.0]])
    ms = [Measurement(value=np.array([5.2, 0.01]), covariance=np.diag([0.1**2, 0.01**2]), seen=True),
          Measurement(value=np.array([4.6, -0.03]), covariance=np.diag([0.1**2, 0.01**2]), seen=True)]
    out = evaluate({"litter": ms}, {"litter": truth})["litter"]
    assert out["distance_z_median"] == pytest.approx(3.0)  # median of 2 and 4
    assert out["angle_z_median"] == pytest.approx(2.0)  # median of 1 and 3
    assert "distance_z_median" not in evaluate_arrays("litter", truth, [True, True], truth)
