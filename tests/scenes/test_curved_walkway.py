"""Explicit walkway pieces (issue 17): arcs of constant curvature, U-turns, sharp corners.

Ground truth on an arc is checked against hand-computed points of a circle of known
radius; the spec keys against one-line refusals."""
import math

import numpy as np
import pytest

from modules.errors import UserError
from scenes import layout as lay
from scenes.layout import LayoutConfig, WalkwayPiece, on_walkway, point_at, walkway_pose
from scenes.spec import load_spec

R = 5.0
NO_OBJECTS = {"litter_count": (0, 0), "obstacle_count": (0, 0)}


def _u_turn(turn_deg=180.0):
    """10 m along +x, a left arc of radius 5 m about (10, 5) turning turn_deg, 10 m on."""
    pieces = (WalkwayPiece(kind="straight", length_m=10.0),
              WalkwayPiece(kind="arc", length_m=R * math.radians(abs(turn_deg)), turn_deg=turn_deg),
              WalkwayPiece(kind="straight", length_m=10.0))
    cfg = LayoutConfig(length_m=sum(p.length_m for p in pieces), pieces=pieces, **NO_OBJECTS)
    return lay.make_walkway(cfg, np.random.default_rng(0))


def test_u_turn_centre_line_vertices_lie_on_the_circle():
    line, curv = _u_turn()
    arc = curv != 0
    assert arc.sum() == WalkwayPiece(kind="arc", length_m=R * math.pi, turn_deg=180).n_chords == 30
    idx = np.flatnonzero(arc)
    verts = line[np.r_[idx, idx[-1] + 1]]                          # the arc's vertices
    np.testing.assert_allclose(np.hypot(*(verts - [10.0, 5.0]).T), R, atol=1e-12)
    np.testing.assert_allclose(line[-1], [0.0, 10.0], atol=1e-12)   # back along -x, 2R over
    np.testing.assert_allclose(curv[arc], 1 / R)


@pytest.mark.parametrize("alpha_deg", [0.0, 17.0, 45.0, 90.0, 133.0, 179.0])
@pytest.mark.parametrize("r", [4.2, 5.0, 5.7])
def test_truth_on_the_arc_is_the_circles(alpha_deg, r):
    """A point at radius r from the centre (10, 5), alpha past the arc's start: offset =
    R - r (left of the centre line is inside the left turn), tangent yaw = alpha."""
    line, curv = _u_turn()
    a = math.radians(alpha_deg)
    xy = np.array([10 + r * math.sin(a), 5 - r * math.cos(a)])
    offset, yaw = lay.walkway_tangent(line, xy, curv)
    assert offset == pytest.approx(R - r, abs=1e-12)
    assert math.cos(yaw - a) == pytest.approx(1.0, abs=1e-12)
    offset, heading = walkway_pose(line, xy, a + 0.3, curv)
    assert heading == pytest.approx(0.3, abs=1e-12)
    assert bool(on_walkway(line, 2.0, xy, curv)) == (abs(R - r) <= 1.0)


def test_right_arc_offset_sign_and_tangent():
    """A right turn (turn_deg < 0) of radius 5 about (10, -5): a point at radius 4 from the
    centre is 1 m right of the centre line (offset -1); the tangent turns clockwise."""
    line, curv = _u_turn(-90.0)
    a = math.radians(30.0)
    xy = np.array([10 + 4 * math.sin(a), -5 + 4 * math.cos(a)])
    offset, yaw = lay.walkway_tangent(line, xy, curv)
    assert offset == pytest.approx(-1.0, abs=1e-12)
    assert yaw == pytest.approx(-a, abs=1e-12)


def test_point_at_walks_the_arc_exactly():
    line, curv = _u_turn()
    a = math.radians(70.0)
    xy, yaw = point_at(line, [10 + R * a], [0.5], curv)   # 0.5 m left = radius 4.5
    np.testing.assert_allclose(xy[0], [10 + 4.5 * math.sin(a), 5 - 4.5 * math.cos(a)], atol=1e-12)
    assert yaw[0] == pytest.approx(a, abs=1e-12)
    end, yaw_end = point_at(line, [10 + R * math.pi + 4.0], [0.0], curv)
    np.testing.assert_allclose(end[0], [6.0, 10.0], atol=1e-12)
    assert abs(yaw_end[0]) == pytest.approx(math.pi, abs=1e-12)


def test_on_walkway_at_the_arc_and_the_ends():
    line, curv = _u_turn()
    pts = np.array([[10.0, 0.9], [10.0, 1.1], [15.9, 5.0], [16.1, 5.0], [-0.1, 10.0], [0.1, 10.0]])
    np.testing.assert_array_equal(on_walkway(line, 2.0, pts, curv),
                                  [True, False, True, False, False, True])


def test_sharp_corner_truth_is_the_bend_cylinders_arc():
    """A straight turning 90 deg left at (10, 0): outside the corner, at (11, -1), the
    nearest point is the vertex; the local direction is perpendicular to (1, -1), i.e. 45
    deg, and the point is sqrt(2) to the right."""
    pieces = (WalkwayPiece(kind="straight", length_m=10.0),
              WalkwayPiece(kind="straight", length_m=10.0, turn_deg=90.0))
    line, curv = lay.make_walkway(LayoutConfig(length_m=20.0, pieces=pieces, **NO_OBJECTS), None)
    np.testing.assert_allclose(line, [[0, 0], [10, 0], [10, 10]], atol=1e-12)
    offset, yaw = lay.walkway_tangent(line, np.array([11.0, -1.0]), curv)
    assert offset == pytest.approx(-math.sqrt(2)) and yaw == pytest.approx(math.pi / 4)


def test_generated_layout_carries_the_curvature_and_starts_on_the_tangent():
    cfg = load_spec("curved").layout
    a = lay.generate_layout(cfg, np.random.default_rng(3))
    b = lay.generate_layout(cfg, np.random.default_rng(4))
    np.testing.assert_array_equal(a.centerline, b.centerline)   # pieces: no draw
    assert a.curvature is not None and (a.curvature != 0).sum() > 50
    assert a.walkway_pose(a.start_xy, a.start_heading) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert a.on_walkway(a.centerline[40]) and not a.on_walkway(a.centerline[40] + [0.0, 40.0])


@pytest.mark.parametrize("pieces, needle", [
    ((WalkwayPiece(kind="straight", length_m=10.0),
      WalkwayPiece(kind="arc", length_m=2.0, turn_deg=180.0)), "arc radius"),
    ((WalkwayPiece(kind="straight", length_m=20.0),
      WalkwayPiece(kind="straight", length_m=20.0, turn_deg=150.0)), "overlaps itself"),
    ((WalkwayPiece(kind="arc", length_m=2 * math.pi * 5, turn_deg=360.0),
      WalkwayPiece(kind="straight", length_m=10.0)), "overlaps itself"),
    (tuple(WalkwayPiece(kind="arc", length_m=10.0, turn_deg=5.0) for _ in range(21)),
     "walkway boxes"),
])
def test_impossible_pieces_are_refused(pieces, needle):
    with pytest.raises(UserError, match=needle):
        LayoutConfig(length_m=sum(p.length_m for p in pieces), pieces=pieces, **NO_OBJECTS)


@pytest.mark.parametrize("kw, needle", [({"kind": "spiral", "length_m": 1.0}, "kind"),
                                        ({"kind": "arc", "length_m": 0.0}, "length_m"),
                                        ({"kind": "straight", "length_m": 1.0,
                                          "turn_deg": 170.0}, "turn_deg"),
                                        ({"kind": "arc", "length_m": 1.0,
                                          "turn_deg": 400.0}, "turn_deg")])
def test_bad_piece_fields(kw, needle):
    with pytest.raises(UserError, match=needle):
        WalkwayPiece(**kw)


def test_spec_pieces_and_their_refusals(tmp_path):
    spec = load_spec("curved")
    assert spec.layout.length_m == pytest.approx(150.0)
    assert [p.kind for p in spec.layout.pieces][:4] == ["straight", "arc", "straight", "arc"]
    piece = '[[walkway.piece]]\nkind = "arc"\nlength_m = 20.0\nturn_deg = 60.0\n'
    path = tmp_path / "s.toml"
    cases = {
        "": None,
        "[walkway]\nlength_m = 30.0\n": "must equal the pieces' total",
        "[walkway]\nmax_turn_deg = 5.0\n": "not both",
        piece.replace("turn_deg", "turn") : "unknown key",
        piece.replace('kind = "arc"\n', ""): "kind missing",
        piece.replace('"arc"', '"spiral"'): "unknown piece kind",
        piece.replace("20.0", '"long"'): "wrong type",
    }
    for extra, needle in cases.items():
        text = (piece + extra) if extra.startswith("[walkway]") or not extra else extra
        path.write_text(text + "[objects]\nlitter_count = [5, 5]\nobstacle_count = [5, 5]\n")
        if needle is None:
            assert load_spec(path, check_templates=False).layout.length_m == pytest.approx(20.0)
            continue
        with pytest.raises(UserError, match=needle) as err:
            load_spec(path, check_templates=False)
        assert "\n" not in str(err.value) and str(path) in str(err.value)


@pytest.mark.parametrize("preset", ["curved", "turns"])
def test_walkway_tangents_equal_the_one_point_calls(preset):
    """The batched walkway truth (one projection for many points of one walkway, the irl
    sampler's and KinematicWalkway's path) is walkway_tangent's, bit for bit, near arcs,
    chords and bend vertices."""
    layout = lay.generate_layout(load_spec(preset).layout, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    vertices = layout.centerline[rng.integers(0, len(layout.centerline), 300)]
    xy = vertices + rng.uniform(-5, 5, (300, 2))
    offsets, yaws = lay.walkway_tangents(layout.centerline, xy, layout.curvature)
    for i in range(len(xy)):
        assert (offsets[i], yaws[i]) == lay.walkway_tangent(layout.centerline, xy[i], layout.curvature)
