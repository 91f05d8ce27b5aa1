"""ChainProfile: eq. 1, Table I points, arc lengths and construction checks."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

import exodesign as ex
from exodesign.conic import ellipse_arc_length, tangent_from_point


def test_paper_points_reproduced_to_1mm(paper_profile):
    p = paper_profile
    np.testing.assert_allclose(p.A, [0.0, 0.015], atol=1e-3)
    np.testing.assert_allclose(p.B, [-0.034, 0.128], atol=1e-3)
    np.testing.assert_allclose(p.C, [-0.171, 0.139], atol=1e-3)


def test_table_i_step_and_kink_at_B(paper_profile):
    # the issue quotes 0.52 mm and slopes -1.4017 (ellipse) and -1.3868 (circle)
    assert paper_profile.c0_gap == pytest.approx(0.52e-3, abs=0.005e-3)
    xb = paper_profile.x_b
    se = float(paper_profile.slope(xb))
    sc = float(paper_profile.slope(xb - 1e-12))
    assert se == pytest.approx(-1.4017, abs=1e-4)
    assert sc == pytest.approx(-1.3868, abs=1e-4)
    assert paper_profile.slope_jump == pytest.approx(sc - se, abs=1e-8)


def test_slope_matches_finite_difference(paper_profile, rng):
    x = np.concatenate([rng.uniform(-0.0335, -0.001, 50), rng.uniform(-0.1705, -0.0345, 50)])
    h = 1e-7
    fd = (paper_profile.y(x + h) - paper_profile.y(x - h)) / (2 * h)
    np.testing.assert_allclose(paper_profile.slope(x), fd, rtol=1e-6, atol=1e-8)


def test_slope_vertical_at_A(paper_profile):
    assert paper_profile.slope(0.0) == -np.inf


def test_arc_length_matches_quadrature(paper_profile):
    p = paper_profile
    for x in (-0.01, -0.034, -0.08, -0.171):
        def speed(u):
            return math.sqrt(1.0 + float(p.slope(u)) ** 2)
        # parametrise by x; the vertical tangent at A is integrable but quad needs the split
        if x >= p.x_b:
            ref = quad(speed, x, -1e-12, limit=200)[0]
        else:
            ref = quad(speed, p.x_b, -1e-12, limit=200)[0] + quad(speed, x, p.x_b - 1e-13, limit=200)[0]
        assert float(p.arc_length_to_A(x)) == pytest.approx(ref, abs=2e-6)


@pytest.mark.parametrize("ax,ay", [(0.125, 0.165), (0.2, 0.05), (0.09, 0.09)])
def test_ellipse_arc_length_exact(ax, ay):
    for t0, t1 in [(0.0, 0.7), (0.3, 2.9), (1.0, math.pi)]:
        ref = quad(lambda t: math.hypot(ax * math.sin(t), ay * math.cos(t)), t0, t1, epsabs=1e-15)[0]
        assert float(ellipse_arc_length(ax, ay, t0, t1)) == pytest.approx(ref, rel=1e-12)


def test_tangent_from_point_is_tangent(rng):
    cx, cy, ax, ay = 0.1, -0.2, 0.3, 0.15
    ang = rng.uniform(-np.pi, np.pi, 200)
    r = rng.uniform(1.05, 4.0, 200)
    px = cx + ax * r * np.cos(ang)
    py = cy + ay * r * np.sin(ang)
    for side in (1, -1):
        t, outside = tangent_from_point(cx, cy, ax, ay, px, py, side=side)
        assert outside.all()
        ex_, ey_ = cx + ax * np.cos(t), cy + ay * np.sin(t)
        tx, ty = -ax * np.sin(t), ay * np.cos(t)
        # P lies on the tangent line at E
        cross = tx * (py - ey_) - ty * (px - ex_)
        np.testing.assert_allclose(cross, 0.0, atol=1e-12)
        # and the ellipse centre is on the requested side of the ray P -> E
        side_c = (ex_ - px) * (cy - py) - (ey_ - py) * (cx - px)
        assert np.all(np.sign(side_c) == -side)


def test_summary_lists_constants(paper_profile):
    text = paper_profile.summary()
    assert "0.1070" in text and "0.520 mm" in text and "C(-0.1710, +0.1393)" in text


def test_dict_round_trip(paper_profile):
    assert ex.ChainProfile.from_dict(paper_profile.to_dict()) == paper_profile


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(R=-0.09), r"profile\.R = -0\.09 m must be > 0"),
        (dict(a=0.0), r"profile\.a = 0 m must be > 0"),
        (dict(b=-1.0), r"profile\.b"),
        (dict(xe=0.2), r"profile\.xe = 0\.2 m makes the ellipse of eq\. 1 complex"),
        (dict(xc=0.3), r"profile\.xc = 0\.3 m makes the circle of eq\. 1 complex"),
        (dict(x_b=0.01), r"profile\.x_b = 0\.01 m must be < 0"),
        (dict(x_c=-0.02), r"profile\.x_c = -0\.02 m must be < x_b"),
        (dict(ye=float("nan")), r"profile\.ye must be finite"),
    ],
)
def test_bad_profile_raises(change, match):
    d = ex.ChainProfile.paper().to_dict() | change
    with pytest.raises(ex.InputError, match=match):
        ex.ChainProfile(**d)


def test_non_numeric_profile_raises_type_error():
    d = ex.ChainProfile.paper().to_dict() | dict(a="wide")
    with pytest.raises(ex.InputTypeError, match=r"profile\.a must be a real number"):
        ex.ChainProfile(**d)


def test_x_outside_domain_raises(paper_profile):
    with pytest.raises(ex.InputError, match=r"x = 0\.01 m is outside the profile domain \[-0\.171, 0\] m"):
        paper_profile.y(0.01)
    with pytest.raises(ex.InputError, match=r"x = -0\.2 m is outside"):
        paper_profile.arc_length_to_A(np.array([-0.1, -0.2]))
