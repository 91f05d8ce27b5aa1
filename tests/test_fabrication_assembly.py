"""The kit in motion: poses by the tendon route and the interference sweep, 0-145 deg."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exodesign.fabrication import SWEEP_DEG, interference_sweep, motion_parts, pose_kit
from exodesign.routing import contact_state, route


def test_sweep_passes(paper_kit):
    sw = paper_kit[1].sweep
    assert sw["ok"] and sw["interferences"] == []
    assert sw["theta_deg"] == pytest.approx(list(np.arange(0.0, 146.0, 5.0)))
    assert sw["pairs_checked"] > 20


def test_poses_follow_the_route(paper_chain_kit, reference_design):
    kit = paper_chain_kit
    chain, prof, att = kit.chain, reference_design.profile, reference_design.attachment
    n = chain.geometry.n_elements
    locked_prev = 0
    for deg in SWEEP_DEG:
        th = math.radians(deg)
        T, locked = pose_kit(motion_parts(kit), chain, prof, att, th)
        assert locked >= locked_prev  # more of the chain forms as the knee flexes
        locked_prev = locked
        for i in range(locked):
            assert T[f"element_{i + 1}"] == pytest.approx(np.eye(3))  # locked: calf-fixed, in the profile pose
        r = route(prof, att, np.array([th]))
        E, D = r.E[0] * 1e3 - att.offset * 1e3, r.D[0] * 1e3 - att.offset * 1e3
        phi = math.atan2(*(D - E)[::-1])
        for i in range(locked, n):  # free: the chord lies along E->D unless a joint limit holds it
            a = chain.frames[i, 2] + math.atan2(T[f"element_{i + 1}"][1, 0], T[f"element_{i + 1}"][0, 0])
            turn = (a - phi + math.pi) % (2 * math.pi) - math.pi
            assert abs(turn) < 1e-6 or abs(turn) > math.radians(0.5)
            if i > locked:
                prev = chain.frames[i - 1, 2] + math.atan2(T[f"element_{i}"][1, 0], T[f"element_{i}"][0, 0])
                assert abs((a - prev + math.pi) % (2 * math.pi) - math.pi) < 1e-6  # free ones in one line
        # the thigh mount turns by theta about the knee centre
        assert math.atan2(T["thigh_mount"][1, 0], T["thigh_mount"][0, 0]) == pytest.approx(th)
        o = -att.offset * 1e3
        assert T["thigh_mount"][:2, :2] @ o + T["thigh_mount"][:2, 2] == pytest.approx(o)
    assert contact_state(prof, att, math.radians(145.0)) == "C" and locked_prev == n  # fully developed


def test_sweep_finds_an_interference(paper_chain_kit, reference_design):
    """The checker itself: a thigh mount moved onto the chain is reported with the parts it hits."""
    kit = paper_chain_kit
    parts = motion_parts(kit)  # the elements whole, as they move
    q = kit.chain.joints[2]
    lo = np.asarray(parts["thigh_mount"][0].bounding_box())
    centre = 0.5 * (lo[:2] + lo[3:5])
    parts["thigh_mount"] = (parts["thigh_mount"][0].translate((q[0] - centre[0], q[1] - centre[1], 0.0)), "calf")
    sw = interference_sweep(parts, kit.chain, reference_design.profile, reference_design.attachment,
                            theta_deg=[0.0, 90.0])
    assert not sw.ok
    hit = {(a, b) for _, a, b, _, _ in sw.interferences}
    assert any("thigh_mount" in pair and ("element_2" in pair or "element_3" in pair) for pair in hit)


def test_press_fit_allowance_does_not_hide_an_oversize_pin(paper_chain_kit, reference_design):
    """The sweep lets a pin overlap the element behind by the press-fit annulus only: the kit's own pin passes, the
    same pin 10 % larger about its axis (0.1 mm radial, about 0.6 mm^2 more per section) is reported with that
    element."""
    kit = paper_chain_kit
    p = kit.chain.pins[0]
    names = ("element_1", "element_2", "pin_1")
    parts = {nm: motion_parts(kit)[nm] for nm in names}
    args = (kit.chain, reference_design.profile, reference_design.attachment)
    assert interference_sweep(parts, *args, theta_deg=[145.0]).ok
    pin, role = parts["pin_1"]
    big = pin.translate((-p[0], -p[1], 0.0)).scale((1.1, 1.1, 1.0)).translate((p[0], p[1], 0.0))
    sw = interference_sweep(dict(parts, pin_1=(big, role)), *args, theta_deg=[145.0])
    assert not sw.ok and any({a, b} == {"element_1", "pin_1"} for _, a, b, _, _ in sw.interferences)


def test_element_bolts_clear_the_kit_over_the_motion(paper_chain_kit, reference_design):
    """The bolts joining the element halves (chain.clamp_holes) stand out of the side faces: an ISO 4762 M3 head
    (d 5.5 x 3) on +z, an ISO 10511 nylock nut (6.0 across corners, 4 mm high with the thread end) on -z. With them riding
    on their elements, nothing of the kit interferes over the knee's 0-145 deg (the sweep, 5 deg steps)."""
    from exodesign.fabrication import interference_sweep, motion_parts
    from exodesign.manifold_compat import cylinder

    kit = paper_chain_kit
    chain, geo = kit.chain, kit.chain.geometry
    W2 = 0.5 * geo.block_width_m * 1e3
    head = cylinder(3.0, 2.75, 32).translate((0.0, 0.0, W2))
    nut = cylinder(4.0, 3.0, 6).translate((0.0, 0.0, -W2 - 4.0))
    shank = cylinder(2 * W2, 1.5, 32).translate((0.0, 0.0, -W2))
    bolt = head + nut + shank
    parts = motion_parts(kit)
    n_bolts = 0
    for i in range(1, geo.n_elements - 1):
        for k, p in enumerate(chain.clamp_holes[i]):
            parts[f"bolt_{i + 1}_{k}"] = (bolt.translate((float(p[0]), float(p[1]), 0.0)), ("element", i))
            n_bolts += 1
            # the shank runs clear in its hole: the bolt does not overlap its own element
            assert (parts[f"bolt_{i + 1}_{k}"][0] ^ chain.elements[i]).volume() < 1e-6
    assert n_bolts == 2 * (geo.n_elements - 2)
    sw = interference_sweep(parts, chain, reference_design.profile, reference_design.attachment)
    assert sw.ok, sw.interferences[:3]
