"""The population's adapter to the sizing (exodesign.population.sizing_task): options, the design's
belt in the check, and the pass rule shared with ``exodesign check``."""

import dataclasses
import inspect

import numpy as np
import pytest

import exodesign as ex
from exodesign.body.postures import posture_limits
from exodesign.cli import main
from exodesign.elastic import ElasticElement
from exodesign.human import DEFAULT_PAYLOAD_KG, Subject
from exodesign.optimize import optimize_design
from exodesign.population.sizing_task import SIZING_DEFAULTS, check_design, check_matrix, sizing_options
from exodesign.routing import moment_arm
from exodesign.sizing.evaluate import demand_curve, evaluate_design

#: 1.50 m woman: the paper's design clears her tissue model by about 2.3 mm (a positive margin for --margin)
SMALL = Subject(1.50, 25 * 1.50**2, "F")


def test_population_iteration_limit_is_optimize_designs():
    # one limit: a person sized by the population is sized as `fit` would size them
    assert SIZING_DEFAULTS["max_iter"] == inspect.signature(optimize_design).parameters["max_iter"].default == 1000
    with pytest.raises(ex.checks.InputError, match=r"unknown sizing option\(s\) \['maxiter'\]"):
        sizing_options(maxiter=300)


def test_check_design_uses_the_designs_own_belt(reference_design):
    """A design with a weak belt (linear, 200 N at its 200 % limit) delivers less: the check must use
    it; the deliverable assistance is computed here from its definition, min over KFA of
    F_cap L_a / tau, with the moment arm and the demand on the 1 deg grid."""
    weak = ElasticElement("weak", 0.05, 2.0, (0.01, 0.0))  # Y = F / 100 N: 200 N at Y = 2
    d = dataclasses.replace(reference_design, elastic=weak.to_dict())
    tissue = ex.knee_tissue(SMALL.height_m, SMALL.sex)
    got = check_design(d, SMALL, tissue)["max_assist_fraction"]
    th = np.radians(np.arange(0.0, 146.0, 1.0))
    tau, _ = demand_curve(SMALL, th, postures=posture_limits(None, payload_kg=DEFAULT_PAYLOAD_KG))
    la = moment_arm(d.profile, d.attachment, th)
    cap = min(ex.paper.ACTUATOR_FORCE_N, 200.0)
    want = float(np.min(cap * la[tau > 0] / tau[tau > 0]))
    assert got == pytest.approx(want, rel=1e-6)
    assert check_design(reference_design, SMALL, tissue)["max_assist_fraction"] > 1.2 * got  # Type 1 delivers more
    # check_matrix (the chart's path) agrees with it
    assert check_matrix([d], SMALL, tissue)[0, 2] == pytest.approx(got, rel=1e-9)


@pytest.mark.parametrize("excess_mm, passes", [(0.3, True), (0.8, False)])
def test_chart_and_exodesign_check_agree_on_a_borderline_margin(reference_design, reference_design_path,
                                                                excess_mm, passes):
    """A margin 0.3 mm above the design's clearance is within the dense tolerance (0.5 mm): both the
    size chart's rule and ``exodesign check`` pass it; 0.8 mm above, both fail it."""
    tissue = ex.knee_tissue(SMALL.height_m, SMALL.sex)
    ev = evaluate_design(reference_design.profile, reference_design.attachment, SMALL, tissue=tissue,
                         use_shapely=False)
    assert ev.min_clearance_m > 0.001
    margin = round(ev.min_clearance_m + excess_mm * 1e-3, 6)
    protrusion = round(ev.max_protrusion_m + 0.002, 6)  # protrusion passes in both cases
    chart = check_design(reference_design, SMALL, tissue, margin_m=margin, protrusion_max_m=protrusion)
    rc = main(["check", str(reference_design_path), "--height", "1.5", "--mass", f"{SMALL.mass_kg:.6f}",
               "--sex", "F", "--margin", str(margin), "--protrusion", str(protrusion)])
    assert chart["serves"] is passes and rc == (0 if passes else 1)
    assert chart["failed"] == ([] if passes else ["clearance"])
