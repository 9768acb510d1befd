"""Discretiser: bin edges, 0, infinity, outside the field of view, the 441-state index."""
import numpy as np
import pytest

from modules import discretize as dz


def test_distance_edges_are_log_spaced_and_open_ended():
    e = dz.distance_edges()
    assert e.shape == (22,) and e[0] == 0.0 and e[-2] == 20.0 and np.isinf(e[-1])
    steps = np.diff(np.log1p(e[:-1] / 1.0))
    np.testing.assert_allclose(steps, steps[0], rtol=1e-9)


def test_distance_bins_at_edges_zero_and_infinity():
    e = dz.distance_edges()
    k = np.arange(21)
    np.testing.assert_array_equal(dz.distance_bin(e[:-1]), k)  # left-closed
    below = np.nextafter(e[1:-1], -np.inf)
    np.testing.assert_array_equal(dz.distance_bin(below), k[:-1])
    assert dz.distance_bin(0.0) == 0
    assert dz.distance_bin(np.inf) == 20
    assert dz.distance_bin(1e9) == 20
    assert dz.distance_bin(np.nextafter(20.0, 0)) == 19


def test_distance_bin_rejects_negative_and_nan():
    with pytest.raises(ValueError, match="distance_m"):
        dz.distance_bin([-0.1])
    with pytest.raises(ValueError, match="NaN"):
        dz.distance_bin([np.nan])


def test_angle_bins_centre_edges_and_outside_fov_clamped():
    e = dz.angle_edges()
    assert dz.angle_bin(0.0) == 10
    np.testing.assert_array_equal(dz.angle_bin(e[1:-1]), np.arange(1, 21))
    np.testing.assert_array_equal(dz.angle_bin(np.nextafter(e[1:-1], -np.inf)), np.arange(20))
    # symmetric about straight ahead; positive (left) -> higher bins
    a = np.deg2rad([3.0, 10.0, 30.0, 49.0])
    np.testing.assert_array_equal(dz.angle_bin(a) - 10, 10 - dz.angle_bin(-a))
    # outside the field of view: clamped to the edge bins, behind wraps first
    np.testing.assert_array_equal(dz.angle_bin(np.deg2rad([50.0, 51, 90, 179])), 20)
    np.testing.assert_array_equal(dz.angle_bin(np.deg2rad([-50.0, -51, -90, -179])), 0)
    assert dz.angle_bin(np.deg2rad(361.0)) == dz.angle_bin(np.deg2rad(1.0))


def test_object_state_index_and_split():
    s = dz.object_state([0.0, np.inf, 3.0], [0.0, np.deg2rad(60), np.deg2rad(-60)])
    np.testing.assert_array_equal(s, [10, 20 * 21 + 20, dz.distance_bin(3.0) * 21])
    d, a = dz.split_state(s)
    np.testing.assert_array_equal(d * 21 + a, s)
    grid_d, grid_a = np.meshgrid(*dz.object_bin_centres(), indexing="ij")
    np.testing.assert_array_equal(dz.object_state(grid_d.ravel(), grid_a.ravel()), np.arange(441))


def test_walkway_bins_offset_clamped_heading_circular():
    assert dz.offset_bin(0.0) == 10
    np.testing.assert_array_equal(dz.offset_bin([-5.0, -2.0, 2.0, 5.0]), [0, 0, 20, 20])
    e = dz.offset_edges()
    np.testing.assert_array_equal(dz.offset_bin(e[:-1]), np.arange(21))
    assert dz.heading_bin(0.0) == 10
    assert dz.heading_bin(np.pi) == dz.heading_bin(-np.pi) == 0
    assert dz.heading_bin(np.nextafter(np.pi, 0)) == 20
    he = dz.heading_edges()
    np.testing.assert_array_equal(dz.heading_bin(he[:-1]), np.arange(21))
    # the centre bin is centred on 0
    np.testing.assert_allclose(he[10] + he[11], 0.0, atol=1e-12)
    grid_o, grid_h = np.meshgrid(*dz.walkway_bin_centres(), indexing="ij")
    np.testing.assert_array_equal(dz.walkway_state(grid_o.ravel(), grid_h.ravel()), np.arange(441))


def test_vectorised_shapes():
    d = np.full((3, 4), 2.0)
    assert dz.object_state(d, np.zeros((3, 4))).shape == (3, 4)
    assert dz.walkway_state(np.zeros(5), np.zeros(5)).shape == (5,)


@pytest.mark.parametrize("kwargs, field", [({"n_bins": 20}, "n_bins"), ({"d0_m": 0.0}, "d0_m"),
                                           ({"fov_half_deg": 0.0}, "fov_half_deg")])
def test_object_bins_config_validation(kwargs, field):
    with pytest.raises(ValueError, match=field):
        dz.ObjectBinsConfig(**kwargs)


def test_custom_bins_and_split_state_range():
    cfg = dz.ObjectBinsConfig(n_bins=5, d0_m=0.5, d_max_m=8.0, fov_half_deg=30.0)
    assert dz.distance_edges(cfg).shape == (6,)
    assert dz.object_state(np.inf, 1.0, cfg) == 24
    with pytest.raises(ValueError, match="state"):
        dz.split_state(441)


def test_module_states_discretises_every_module_as_module_state():
    from modules.constants import MODULES
    from modules.discretize import module_state, module_states
    rng = np.random.default_rng(3)
    values = np.stack([np.c_[rng.uniform(0, 30, 50), rng.uniform(-np.pi, np.pi, 50)],
                       np.c_[rng.uniform(0, 30, 50), rng.uniform(-1, 1, 50)],
                       np.c_[rng.uniform(-3, 3, 50), rng.uniform(-np.pi, np.pi, 50)]], axis=1)
    values[0, 1] = [np.inf, 0.0]   # no obstacle: the far bin, straight ahead
    got = module_states(values.reshape(5, 10, 3, 2)).reshape(50, 3)
    want = [[module_state(m, v[i]) for i, m in enumerate(MODULES)] for v in values]
    assert got.tolist() == want
    # hand-computed: obstacle at inf straight ahead = last distance bin, centre angle bin
    assert got[0, 1] == 20 * 21 + 10
    with pytest.raises(ValueError, match=r"must end in \(3, 2\)"):
        module_states(np.zeros((4, 2)))


def test_state_bin_distance_is_chebyshev_with_the_walkway_heading_wrapping():
    from modules.discretize import state_bin_distance
    a = np.array([[0 * 21 + 10, 5 * 21 + 0, 10 * 21 + 0]])
    b = np.array([[2 * 21 + 11, 5 * 21 + 20, 11 * 21 + 20]])
    # litter: (2, 1) -> 2; obstacle angle 0 vs 20 does not wrap -> 20; walkway heading
    # 0 vs 20 wraps to 1, offset 1 -> 1
    assert state_bin_distance(a, b).tolist() == [[2, 20, 1]]
    assert state_bin_distance(a, a).tolist() == [[0, 0, 0]]
    with pytest.raises(ValueError, match="must be equal"):
        state_bin_distance(a, b[:, :2])
