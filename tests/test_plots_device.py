"""The device figures: the chain on the leg (Fig. 2), the masked force map, the test bed, the report."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")

from exodesign.plots import canvas, device_pose, plot_device, plot_force_map, plot_testbed  # noqa: E402


def _brute_E(profile, att, theta, n=100_001):
    """E and the chain length A..E by brute force on a dense polyline of eq. 1 (the step at B included)."""
    x = np.linspace(0.0, profile.x_c, n)
    y = np.where(x >= profile.x_b, profile.ellipse_y(np.maximum(x, profile.x_b)), profile.circle_y(np.minimum(x, profile.x_b)))
    P = np.column_stack([x, y]) + att.offset
    D = att.D(theta)
    ang = np.unwrap(np.arctan2(P[:, 1] - D[1], P[:, 0] - D[0]))
    k = int(np.argmax(ang))
    return P[k], float(np.sum(np.hypot(*np.diff(P[: k + 1], axis=0).T))), D


@pytest.mark.parametrize("deg", [0.0, 20.0, 60.0, 100.0, 145.0])
def test_device_pose_locks_the_chain_up_to_E(reference_design, deg):
    prof, att = reference_design.profile, reference_design.attachment
    pose = device_pose(prof, att, math.radians(deg))
    E, s_E, D = _brute_E(prof, att, math.radians(deg))
    assert pose["E"] == pytest.approx(E, abs=2e-4)
    assert pose["s_E"] == pytest.approx(s_E, abs=2e-4)
    assert pose["locked"][-1] == pytest.approx(pose["E"], abs=1e-9)
    # locked + loose hull length is the whole chain (or the loose run stops at D)
    loose = float(np.hypot(*(pose["loose"][1] - pose["loose"][0])))
    total = float(np.sum(np.hypot(*np.diff(pose["locked"], axis=0).T))) + loose
    dE = float(np.hypot(*(D - E)))
    assert total == pytest.approx(min(prof.length + prof.c0_gap, pose["s_E"] + dE), abs=5e-4)
    # the loose run lies on the tendon D-E
    u = (D - pose["E"]) / dE
    v = pose["loose"][1] - pose["E"]
    assert abs(u[0] * v[1] - u[1] * v[0]) < 1e-12
    assert len(pose["joints_locked"]) + len(pose["joints_loose"]) == 4


def test_plot_device_keeps_D_inside_the_axes_in_mm(reference_design):
    fig = canvas.figure((4, 6))
    ax = fig.add_subplot()
    plot_device(_tissue(), reference_design.profile, reference_design.attachment, 0.0, ax)
    D = reference_design.attachment.D(0.0) * 1e3
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < D[0] < x1 and y0 < D[1] < y1
    assert "[mm]" in ax.get_xlabel() and "[mm]" in ax.get_ylabel()
    labels = ax.get_legend_handles_labels()[1]
    assert "chain locked A..E" in labels and "chain loose beyond E" in labels and "D (Bowden termination)" in labels


def _tissue():
    from exodesign.tissue import knee_tissue

    return knee_tissue(1.89, "M")


def test_force_map_masks_unbalanced_postures_and_keeps_the_star_inside():
    ada = np.radians(np.arange(-40.0, 0.5, 1.0))
    kfa = np.radians(np.arange(0.0, 145.5, 1.0))
    A, K = np.meshgrid(np.degrees(ada), np.degrees(kfa), indexing="ij")
    F = 10.0 * K  # 0..1450 N
    bal = K < 100 - A  # a region with no balance, top right
    F = np.where(bal, F, 0.0)
    fig = canvas.figure((6, 4))
    ax = fig.add_subplot()
    plot_force_map(ada, kfa, F, ax, worst=(-40.0, 145.0), limit_N=400.0, balanced=bal)
    mesh = ax.collections[0]
    arr = mesh.get_array()
    assert np.ma.count_masked(arr) == int((~bal).sum())
    # the contour of 400 N is the line K = 40 deg only: no iso-line along the edge of the masked region
    seg = np.vstack([p.vertices for c in ax.collections[1:] for p in c.get_paths()])
    assert np.allclose(seg[:, 0], 40.0, atol=0.6)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < 145.0 < x1 - 1.0 and y0 + 0.5 < -40.0 < y1
    assert "no balanced posture" in ax.get_legend_handles_labels()[1] or any(
        t.get_text() == "no balanced posture" for t in ax.get_legend().get_texts())


def test_testbed_plot_draws_each_stretch_and_the_paper_point():
    th = np.arange(0.0, 146.0)
    fig = canvas.figure((6, 4))
    ax = fig.add_subplot()
    plot_testbed(th, {"50 %": th * 0.1, "200 %": th * 0.3}, ax)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:2] == ["belt stretch 50 %", "belt stretch 200 %"] and "38 N m" in labels[2]


def _png_size(png: bytes):
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", png[16:24])


def test_report_png_is_legible(reference_design):
    from exodesign.human import Subject
    from exodesign.optimize import evaluate_design, required_force_map

    s = Subject(1.89, 100.0, "M")
    d = reference_design.replace(subject={"height_m": 1.89, "mass_kg": 100.0, "sex": "M"})
    fm = required_force_map(s, d.profile, d.attachment, kfa=np.radians(np.arange(0.0, 146.0, 5.0)))
    ev = evaluate_design(d.profile, d.attachment, s)
    png = plot_report(d, fm, ev)
    w, h = _png_size(png)
    assert w >= 16 * 100 and h >= 10 * 100  # >= 100 dpi even when asked for less
    from exodesign.plots import report_png

    w, _ = _png_size(report_png(d, _tissue(), force_map=fm, capacity=(ev.theta_deg, ev.capacity_Nm, ev.demand_Nm)))
    assert w == 16 * 110  # the default


def plot_report(d, fm, ev):
    from exodesign.plots import report_png

    return report_png(d, _tissue(), force_map=fm, capacity=(ev.theta_deg, ev.capacity_Nm, ev.demand_Nm), dpi=72)


def test_fig2_poses_share_a_scale_and_name_their_own_contact_state(reference_design):
    """Fig. 2's legend is shared by the four poses: it names no pose's contact state; each title names
    its own (checked against route()), and the four panels have one scale."""
    from exodesign.plots import plot_device_poses
    from exodesign.routing import route

    angles = (0, 60, 100, 145)
    fig = canvas.figure((16, 6))
    axs = [fig.add_subplot(1, 4, i + 1) for i in range(4)]
    handles, labels = plot_device_poses(_tissue(), reference_design.profile, reference_design.attachment,
                                        np.radians(angles), axs)
    states = route(reference_design.profile, reference_design.attachment, np.radians(angles)).state_names
    assert len(set(states)) >= 3  # the poses differ: a legend taken from one of them would be wrong elsewhere
    assert "E (tangent point)" in labels and not any(lab.startswith("E (on") for lab in labels)
    assert len(labels) == len(set(labels)) and "chain loose beyond E" in labels  # at 0 deg, not at 145 deg
    for ax, a, st in zip(axs, angles, states):
        assert ax.get_title().startswith(f"KFA {a}") and ax.get_title().endswith(f"E on {st}")
    assert len({ax.get_xlim() for ax in axs}) == 1 and len({ax.get_ylim() for ax in axs}) == 1
    for ax, a in zip(axs, angles):  # the shared limits still hold every pose's D
        D = reference_design.attachment.D(math.radians(a)) * 1e3
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        assert x0 < D[0] < x1 and y0 < D[1] < y1
