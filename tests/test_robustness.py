"""Robustness Monte Carlo: perturbed moment arm against virtual work, the gait2392 knee, the CLI."""

import numpy as np
import pytest

from exodesign.checks import InputError
from exodesign.cli import main
from exodesign.human import Subject
from exodesign.population.robustness import (
    Perturbations, draw_perturbations, gait2392_knee, perturbed_moment_arm, robustness)
from exodesign.routing import Attachment, moment_arm, path_length

TH = np.radians(np.arange(0.0, 145.1, 5.0))


def test_no_perturbation_is_the_nominal_design(reference_design):
    d = reference_design
    assert np.array_equal(perturbed_moment_arm(d.profile, d.attachment, TH), moment_arm(d.profile, d.attachment, TH))
    zero = Perturbations(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3), np.zeros(3))
    r = robustness(d, Subject(1.75, 75.0, "M"), zero, moving_knee=False)
    assert np.array_equal(r.moment_arm_error_m, np.zeros_like(r.moment_arm_m))
    # the estimator fed with the static model's reaction reproduces the knee torque (rounding only)
    assert np.max(np.abs(r.torque_error)) < 1e-12


def test_donning_offsets_are_a_moved_attachment(reference_design, rng):
    # fixed knee: moving D by dD and the chain by dA is the public routing of a changed attachment
    p, a = reference_design.profile, reference_design.attachment
    dD, dA = rng.uniform(-0.01, 0.01, 2), rng.uniform(-0.005, 0.005, 2)
    moved = Attachment(a.c1 - dA[1], a.c2 + dA[0], a.c3 + dD[1], a.c4 + dD[0])
    np.testing.assert_allclose(perturbed_moment_arm(p, a, TH, dD, dA), moment_arm(p, moved, TH), rtol=0, atol=1e-15)


def test_moving_knee_moment_arm_is_dL_dtheta(reference_design, rng):
    """Virtual work: the true arm equals the derivative of the exact path length (elliptic integrals)."""
    p, a = reference_design.profile, reference_design.attachment
    knee = gait2392_knee()
    for _ in range(3):
        dD, dA, s = rng.uniform(-0.01, 0.01, 2), rng.uniform(-0.005, 0.005, 2), rng.uniform(0.8, 1.2)
        la = perturbed_moment_arm(p, a, TH, dD, dA, s)
        h = 1e-6
        fd = []
        for t in TH:
            L = []
            for tt in (t - h, t + h):
                dp, _ = knee.displacement(np.array([tt]), s)
                att = Attachment(a.c1 - dA[1], a.c2 + dA[0], a.c3 + dD[1] - dp[0, 1], a.c4 + dD[0] - dp[0, 0])
                L.append(path_length(p, att, np.array([tt]))[0])
            fd.append((L[1] - L[0]) / (2 * h))
        np.testing.assert_allclose(la, fd, atol=1e-8)


def test_gait2392_knee_through_its_knots():
    k = gait2392_knee()
    for name, j in (("tx", 0), ("ty", 1)):
        q, v = k.knots[name]
        dp, _ = k.displacement(-q)  # theta = -q; differences between knots are the published ones
        np.testing.assert_allclose(dp[:, j] - dp[0, j], v - v[0], atol=1e-12)
    dp, ddp = k.displacement(np.array([0.0, 2.0944, 2.0944 + np.radians(25.0)]))
    assert np.all(dp[0] == 0.0)
    # beyond the last knot (-120 deg) the translation continues on its end slope
    assert dp[2, 1] == pytest.approx(dp[1, 1] + ddp[1, 1] * np.radians(25.0), abs=1e-12)
    # the femur's 26.7 mm roll-back at 120 deg (ty -0.3963 -> -0.4226 m): the joint moves distally
    assert dp[1, 1] == pytest.approx(-0.0267, abs=3e-4)
    # scaling is linear, as OpenSim scales tx and ty with the femur
    np.testing.assert_allclose(k.displacement(np.radians([60.0]), 1.1)[0], 1.1 * k.displacement(np.radians([60.0]))[0])


def test_perturbation_draws():
    a = draw_perturbations(20000, 4)
    b = draw_perturbations(20000, 4)
    assert np.array_equal(a.dD, b.dD) and len(a) == 20000
    assert np.abs(a.dD).max() <= 0.010 and np.abs(a.dA).max() <= 0.005 and np.degrees(np.abs(a.imu_shank).max()) <= 5
    # uniform on +-h: standard deviation h / sqrt(3)
    assert a.dD.std(axis=0) == pytest.approx([0.010 / 3**0.5] * 2, rel=0.03)
    with pytest.raises(InputError, match=r"--samples = 0 must be an integer >= 1"):
        draw_perturbations(0)
    with pytest.raises(InputError, match=r"d_half_m = 0.2 m is outside"):
        draw_perturbations(5, d_half_m=0.2)


def test_imu_error_alone_changes_only_the_torque(reference_design):
    n = 50
    pert = Perturbations(np.zeros((n, 2)), np.zeros((n, 2)), np.radians(np.linspace(-5, 5, n)), np.zeros(n))
    r = robustness(reference_design, Subject(1.75, 75.0, "M"), pert, moving_knee=False)
    assert np.all(r.moment_arm_error_m == 0.0)
    assert np.max(np.abs(r.torque_error)) > 0.01


def test_cli_robustness(tmp_path, capsys):
    import json
    f = tmp_path / "p.json"
    f.write_text(json.dumps({"sex": "M", "stature_mm": 1750}))
    out = tmp_path / "rob"
    args = ["robustness", "designs/exo-muscle-paper.json", "designs/exo-muscle-paper.json", "--samples", "200",
            "--subject", str(f), "--out", str(out)]
    assert main(args) == 0
    text = (out / "robustness.csv").read_text()
    assert text.startswith("# exodesign robustness: 200 samples") and text.count("\n") == 3 + 1 + 2 * 30
    assert (out / "robustness.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    assert main(args) == 2
    assert "holds files of an earlier run (robustness.csv, robustness.png); pass --force" in capsys.readouterr().err
    assert main(args[:-2] + ["--out", str(tmp_path / "b"), "--samples", "0"]) == 2
    assert "--samples = 0 must be an integer >= 1" in capsys.readouterr().err
    assert main(["robustness", "designs/exo-muscle-paper.json", "--out", str(tmp_path / "c")]) == 2
    assert "records no subject; give --subject" in capsys.readouterr().err


def test_route_arrays_is_the_routing_of_each_attachment(reference_design, rng):
    """The public array core with a different attachment per sample equals ``route`` of each one (the
    broadcasting), and its moment arm is the derivative of each attachment's exact path length (virtual
    work; ``moment_arm`` itself is built on ``route_arrays``, so it is no check)."""
    from exodesign.routing import route, route_arrays

    p, a = reference_design.profile, reference_design.attachment
    n = 7
    c = [a.c1 + rng.uniform(-4e-3, 4e-3, (n, 1)), a.c2 + rng.uniform(-4e-3, 4e-3, (n, 1)),
         a.c3 + rng.uniform(-0.01, 0.01, (n, 1)), a.c4 + rng.uniform(-0.01, 0.01, (n, 1))]
    Dx, Dy, rx, ry = route_arrays(p, TH, *c)
    assert Dx.shape == (n, TH.size)
    for i in range(n):
        r = route(p, Attachment(*(float(ci[i, 0]) for ci in c)), TH)
        np.testing.assert_allclose(np.c_[Dx[i], Dy[i]], r.D, rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.c_[Dx[i] + rx[i], Dy[i] + ry[i]], r.E, rtol=0, atol=1e-15)
    la = (rx * Dy - ry * Dx) / np.hypot(rx, ry)
    h = 1e-6
    for i in range(n):
        att = Attachment(*(float(ci[i, 0]) for ci in c))
        fd = (path_length(p, att, TH + h) - path_length(p, att, TH - h)) / (2 * h)
        np.testing.assert_allclose(la[i], fd, rtol=0, atol=1e-8)
    # the plain-float path (an Attachment's constants) is the same computation
    assert np.array_equal(np.stack(route_arrays(p, TH, a.c1, a.c2, a.c3, a.c4)),
                          np.stack(route_arrays(p, TH, *(np.full(TH.size, v) for v in (a.c1, a.c2, a.c3, a.c4)))))


def test_route_arrays_refuses_bad_input(reference_design):
    from exodesign.routing import route_arrays

    p, a = reference_design.profile, reference_design.attachment
    with pytest.raises(InputError, match=r"c3 must be finite, got nan"):
        route_arrays(p, TH, a.c1, a.c2, np.array([a.c3, np.nan]), a.c4)
    with pytest.raises(InputError, match=r"c4 must be finite, got inf"):
        route_arrays(p, TH, a.c1, a.c2, a.c3, float("inf"))
    with pytest.raises(InputError, match=r"shapes .* do not broadcast"):
        route_arrays(p, TH, np.full(3, a.c1), a.c2, a.c3, a.c4)
    with pytest.raises(InputError, match=r"theta = .* is outside the valid range"):
        route_arrays(p, np.radians([200.0]), a.c1, a.c2, a.c3, a.c4)
    # the second sample puts D (at 0 deg: (c4, c3)) on a point inside the chain: the hull's centroid
    from exodesign.routing import taut_hull

    u, v = taut_hull(p).vertices.mean(axis=0)
    with pytest.raises(InputError, match=r"D lies inside the chain profile at theta = 0.000 deg \(1 angle"):
        route_arrays(p, 0.0, a.c1, a.c2, np.array([a.c3, v - a.c1]), np.array([a.c4, u + a.c2]))
