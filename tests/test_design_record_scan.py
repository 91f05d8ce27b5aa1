"""Review of 693db59: the design record reuses the optimizer's demand scan only for the same subject,
envelope and payload; for any other it scans again (the record equals a fresh scan's)."""
from dataclasses import replace
from functools import lru_cache

import pytest

from exodesign.design import design_from_optimization
from exodesign.human import Subject
from exodesign.optimize import optimize_design


@lru_cache(maxsize=1)
def _sized():  # one sizing for every case (about 1 s)
    s = Subject(1.75, 76.6, "M")
    return s, optimize_design(s, n_starts=1)


@pytest.mark.parametrize("other", [dict(subject=Subject(1.60, 76.6, "M")), dict(subject=Subject(1.75, 60.0, "M")),
                                   dict(payload_kg=5.0), dict(postures="extreme"), dict(postures="paper")])
def test_the_record_for_another_subject_or_envelope_is_scanned_again(other):
    s, r = _sized()
    assert r.demand is not None and r.subject == s
    subject = other.pop("subject", s)
    got = design_from_optimization(r, subject, name="x", **other).to_json_dict()
    want = design_from_optimization(replace(r, demand=None), subject, name="x", **other).to_json_dict()
    assert got == want
    # and the reuse matters: another subject, payload or envelope changes the required force
    same = design_from_optimization(r, s, name="x").to_json_dict()
    assert got["max_required_force_N"] != same["max_required_force_N"]
