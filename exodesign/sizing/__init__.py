"""Sizing a design for a person: ``evaluate`` (a design on a body: demand, clearance, protrusion,
capacity), ``space`` (the design vector, its bounds on a subject, the starts, the thigh mount's
depth) and ``nlp`` (the CasADi problem, built once per process; imported by
:mod:`exodesign.optimize`, not here, so that this package loads without CasADi). The fits and the
calibration will move here."""

from .evaluate import ChainSection, DesignEvaluation, demand_curve, evaluate_design, felt_protrusion, force_capacity_N
from .space import THIGH_MOUNT_DEPTH_M, DesignSpace

__all__ = ["ChainSection", "DesignEvaluation", "demand_curve", "evaluate_design", "felt_protrusion",
           "force_capacity_N", "THIGH_MOUNT_DEPTH_M", "DesignSpace"]
