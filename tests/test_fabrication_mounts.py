"""The mounts against the body model: the calf saddle on the shin, strap slots, the ferrule seat at D."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exodesign.checks import InputError
from exodesign.fabrication import MountGeometry, thigh_mount_standoff_m
from exodesign.tissue import knee_tissue


def _slice_at_y(solid, y):
    """(k, 2) vertices (x, z) of the section y = const (turned so that y is the slicing axis)."""
    m = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0]])  # (x, y, z) -> (x, z, -y)
    polys = solid.transform(m).slice(-float(y)).to_polygons()
    return np.vstack([np.asarray(p) for p in polys]) if polys else np.zeros((0, 2))


def test_calf_saddle_follows_the_shin(paper_chain_kit, reference_design):
    kit = paper_chain_kit
    att = reference_design.attachment
    shank = knee_tissue(1.89, "M").primitive("shank")  # the design records no subject: the paper's person
    axis_x = (shank.p0[0] - att.c2) * 1e3  # calf axis in the profile frame [mm]
    pad = kit.mounts.pad_m * 1e3
    calf = kit.parts["calf_mount"][0]
    lo, hi = calf.bounding_box()[1], calf.bounding_box()[4]
    for y in np.linspace(lo + 8.0, hi - 8.0, 5):
        xz = _slice_at_y(calf, y)
        r = np.hypot(xz[:, 0] - axis_x, xz[:, 1])
        assert r.min() == pytest.approx(shank.radius * 1e3 + pad, abs=0.05)  # on the padded shin, not in it


def test_calf_strap_slots_hold_the_strap(paper_chain_kit, reference_design):
    """Radial rays through the wing, 2 mm + half a slot inside its tip, scanned along y: two free runs of
    (strap + 1 mm), the top and the bottom strap."""
    kit = paper_chain_kit
    g = kit.mounts
    att = reference_design.attachment
    shank = knee_tissue(1.89, "M").primitive("shank")
    axis_x = (shank.p0[0] - att.c2) * 1e3
    calf = kit.parts["calf_mount"][0]
    lo, hi = calf.bounding_box()[1], calf.bounding_box()[4]
    xz = _slice_at_y(calf, lo + 8.0)
    ang = np.arctan2(np.abs(xz[:, 1]), xz[:, 0] - axis_x)
    r_mid = shank.radius * 1e3 + g.pad_m * 1e3 + 0.5 * g.base_thickness_m * 1e3
    a = ang.max() - (2.0 + 0.5 * g.strap_slot_m * 1e3) / r_mid  # the wing tip is the widest angle of the shell
    strap = g.strap_width_m * 1e3
    for sgn in (-1.0, 1.0):
        d = np.array([math.cos(a), 0.0, sgn * math.sin(a)])
        ys = np.arange(lo, hi, 0.25)
        free = np.array([not calf.ray_cast((axis_x, y, 0.0), tuple(np.array([axis_x, y, 0.0]) + 200.0 * d))
                         for y in ys])
        edges = np.flatnonzero(np.diff(free.astype(int)))
        runs = [ys[e1] - ys[e0] for e0, e1 in zip(edges[::2], edges[1::2])]
        assert len(runs) == 2 and all(strap <= r <= strap + 1.5 for r in runs), runs
    assert g.strap_width_m == pytest.approx(0.038)


def test_thigh_seat_at_D(paper_chain_kit, reference_design):
    kit = paper_chain_kit
    att = reference_design.attachment
    thigh = kit.parts["thigh_mount"][0]
    D, a = kit.seat
    Dm = (D - att.offset) * 1e3
    a3 = np.array([a[0], a[1], 0.0])
    p0 = np.array([Dm[0], Dm[1], 0.0])
    assert not thigh.ray_cast(tuple(p0 + 0.5 * a3), tuple(p0 + 80.0 * a3))     # seat and housing hole: open
    assert not thigh.ray_cast(tuple(p0 - 0.05 * a3), tuple(p0 - 80.0 * a3))    # cable hole towards the chain
    rf = 0.5 * kit.mounts.ferrule_diameter_m * 1e3
    perp = np.array([-a[1], a[0], 0.0])
    for s in (2.0, 8.0):  # the seat wall: material around the ferrule
        for side in (-1.0, 1.0):
            q = p0 + s * a3 + side * (rf + 0.8) * perp
            hits = thigh.ray_cast(tuple(q + np.array([0, 0, -30.0])), tuple(q + np.array([0, 0, 30.0])))
            assert len(hits) == 2
    # the fit to the body: D's height over the thigh, from the tissue model directly
    ut = knee_tissue(1.89, "M").primitive("upper_thigh")
    fit = {f.name: f for f in kit.fits}["thigh_mount"]
    assert fit.available_mm == pytest.approx((att.c4 - (ut.p0[0] + ut.radius)) * 1e3, abs=1e-6)
    assert not fit.ok and "move D out" in fit.note  # the paper's D sits 2.7 mm above this thigh


@pytest.mark.parametrize("kwargs, match", [
    (dict(strap_width_m=0.02), r"mounts\.strap_width_m = 0\.02 m is outside the valid range \[0\.025, 0\.05\] m"),
    (dict(strap_width_m=0.06), r"mounts\.strap_width_m = 0\.06 m is outside the valid range"),
    (dict(ferrule_diameter_m=4e-3), r"ferrule_diameter_m = 0\.004 m must exceed housing_diameter_m"),
])
def test_mount_geometry_refuses(kwargs, match):
    with pytest.raises(InputError, match=match):
        MountGeometry(**kwargs)


def test_thigh_mount_standoff_from_the_mesh():
    """A thigh mount built with D exactly the function's standoff above a 60 mm thigh: a ray from the seat's axis
    towards the thigh leaves the ferrule seat at its radius, crosses the seat wall and the saddle shell without a gap
    and leaves the part on its inner face, the pad's thickness above the skin (manifold3d ray casts)."""
    from exodesign.fabrication import thigh_mount

    g, c = MountGeometry(), 0.3e-3
    need = thigh_mount_standoff_m(g, c) * 1e3
    r_t = 60.0
    solid, fit, _ = thigh_mount((0.0, 0.0), (0.0, 1.0), (-(need + r_t), r_t), g, c * 1e3, 2.0)
    assert fit.ok and fit.available_mm == pytest.approx(need)
    y = 0.5 * g.ferrule_length_m * 1e3  # half-way down the seat
    hits = sorted(h.position[0] for h in solid.ray_cast((0.0, y, 0.0), (-(need + 5.0), y, 0.0)))
    rf = 0.5 * (g.ferrule_diameter_m + c) * 1e3
    assert len(hits) == 2                       # one solid run: seat wall + shell
    assert -hits[1] == pytest.approx(rf, abs=0.02)  # the seat (a 48-gon)
    assert -hits[0] == pytest.approx(need - g.pad_m * 1e3, abs=1e-6)  # the inner face, a pad above the skin
    assert hits[1] - hits[0] == pytest.approx(g.base_thickness_m * 1e3 + 1.6, abs=0.02)  # shell + seat wall


@pytest.mark.parametrize("housing, ferrule", [(4e-3, 5e-3), (5e-3, 6e-3), (6e-3, 8e-3)])
def test_thigh_mount_standoff_grows_with_the_ferrule(housing, ferrule):
    g = MountGeometry(housing_diameter_m=housing, ferrule_diameter_m=ferrule)
    base = thigh_mount_standoff_m(g, 0.3e-3)
    assert base == pytest.approx(g.pad_m + g.base_thickness_m + 0.5 * (ferrule + 0.3e-3) + 1.6e-3)
    assert thigh_mount_standoff_m(g.replace(ferrule_diameter_m=ferrule + 2e-3), 0.3e-3) == pytest.approx(base + 1e-3)
    assert thigh_mount_standoff_m() == pytest.approx(11.75e-3)


def test_thigh_mount_standoff_refuses():
    with pytest.raises(InputError, match=r"mounts must be a MountGeometry, got dict"):
        thigh_mount_standoff_m({})
    with pytest.raises(InputError, match=r"clearance_m = 0\.002 m is outside the valid range"):
        thigh_mount_standoff_m(None, 2e-3)


def test_the_sizing_keeps_D_as_far_out_as_the_thigh_mount_needs(tmp_path):
    """The optimizer's lower bound on D's standoff (sizing, below fabrication in the layers) holds the
    default thigh mount (fabrication), and a fresh fit leaves room for the mount it is printed with."""
    from exodesign.design import design_from_optimization
    from exodesign.fabrication import build_kit
    from exodesign.human import Subject
    from exodesign.optimize import optimize_design
    from exodesign.sizing import THIGH_MOUNT_DEPTH_M

    need = thigh_mount_standoff_m()
    assert need <= THIGH_MOUNT_DEPTH_M < need + 0.5e-3  # the constant is the mount's depth, rounded up
    subject = Subject(1.89, 100.0, "M")
    res = optimize_design(subject, n_starts=1)
    design = design_from_optimization(res, subject, name="exo-189cm-M")
    fits = {f.name: f for f in build_kit(design).fits}
    assert fits["thigh_mount"].ok, fits["thigh_mount"].note
    assert design.attachment.c4 > 0  # D in front of the thigh, where the mount sits
