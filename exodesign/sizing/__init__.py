"""Sizing a design for a person: ``evaluate`` (a design on a body: demand, clearance, protrusion,
capacity). The optimizer, the fits and the calibration will move here."""

from .evaluate import ChainSection, DesignEvaluation, demand_curve, evaluate_design, felt_protrusion, force_capacity_N

__all__ = ["ChainSection", "DesignEvaluation", "demand_curve", "evaluate_design", "felt_protrusion",
           "force_capacity_N"]
