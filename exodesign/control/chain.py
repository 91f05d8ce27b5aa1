"""The tendon on the chain, from the exact geometry: wrap angle and capstan friction (section III-C).

A function of a geometry: the controller evaluates it on the design's (its friction feedforward,
with :data:`CHAIN_MU`), the plant on its own offset geometry with its own ``mu``.
"""

from __future__ import annotations

import math

import numpy as np

from ..paper import PAPER_ROUTE_EFFICIENCY, PAPER_ROUTE_WRAP_DEG
from ..routing import route, taut_hull

__all__ = ["CHAIN_MU", "wrap_angle"]

#: Capstan friction coefficient of the tendon on the chain, ``exp(-mu phi) = 0.85`` at ``phi = 100 deg``
#: (the paper's measured efficiency, section III-C): 0.0931.
CHAIN_MU = -math.log(PAPER_ROUTE_EFFICIENCY) / math.radians(PAPER_ROUTE_WRAP_DEG)


def wrap_angle(profile, attachment, theta):
    """Angle the tendon turns through on the chain, from E to the anchor A [rad], >= 0.

    The turning from the free segment's direction D -> E to the chain's tangent at A; zero when the
    tendon touches the chain only at A (state ``"A"``). For the paper's design it is close to the
    knee flexion itself (150 deg at 145 deg).

    Parameters
    ----------
    profile : ChainProfile
    attachment : Attachment
    theta : (...) float, knee flexion [rad]

    Returns
    -------
    (...) float, wrap angle [rad]
    """
    r = route(profile, attachment, theta)
    arc = taut_hull(profile).arcs[0]  # the ellipse arc starts at A
    tx, ty = -arc.tangent(arc.t0)  # the tendon's direction arriving at A
    v = r.E - r.D
    turn = np.arctan2(v[..., 0] * ty - v[..., 1] * tx, v[..., 0] * tx + v[..., 1] * ty)
    return np.maximum(-turn, 0.0)
