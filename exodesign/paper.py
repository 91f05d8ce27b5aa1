"""Published values of the Exo-Muscle paper (Zhang, Ajoudani, Tsagarakis, IEEE RA-L 2021) used by several modules.

One home for each number, so that no module carries its own copy. Table I
lives with the profile (:data:`exodesign.profile.PAPER_TABLE_I`) and eq. 8 with
the belt (:data:`exodesign.elastic.PAPER_EQ8_N`).
"""

__all__ = ["PAPER_EQ6_DEG", "ACTUATOR_FORCE_N", "PAPER_MAX_FORCE_N", "PAPER_WORST_POSE_DEG",
           "PAPER_ROUTE_EFFICIENCY", "PAPER_ROUTE_WRAP_DEG"]

#: Eq. 6: moment arm [m] as a polynomial of the knee flexion in degrees, highest power first.
PAPER_EQ6_DEG = (-2.271e-12, 1.096e-9, -2.462e-7, 2.87e-5, -1.012e-3, 0.074)

#: Continuous tendon force of the TREE Lime actuator with the 45 mm pulley (section IV) [N].
ACTUATOR_FORCE_N = 400.0

#: The paper's maximum required tendon force (section II-B) [N] and its pose (ADA, KFA, HFA) [deg].
PAPER_MAX_FORCE_N = 323.9
PAPER_WORST_POSE_DEG = (-30.0, 50.0, 14.0)

#: Chain (guiding-route) transmission efficiency the paper measured (section III-C): about 85 % with the
#: tendon turned by 100 deg on the route (100 % at 0 deg).
PAPER_ROUTE_EFFICIENCY = 0.85
PAPER_ROUTE_WRAP_DEG = 100.0
