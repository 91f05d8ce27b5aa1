"""The demand over a posture envelope: the workspace scan and the torque map (section II-B).

Required tendon force
---------------------
:func:`scan_workspace` reproduces the paper's workspace study: ADA x KFA on a
grid, HFA swept, only postures inside a posture envelope
(:class:`PostureLimits`: CoP margins in the support, trunk inclination, the
share of the weight on the assisted leg, device mass, payload; presets
``"paper"``, ``"lifting"`` (default), ``"extreme"``) kept,
``F = tau_k / L_a(KFA)``. See :func:`scan_workspace` for the comparison with
the paper's 323.9 N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..checks import InputError
from .postures import PostureLimits, posture_limits
from .segments import Subject
from .statics import DEFAULT_PAYLOAD_KG, _check_payload, _envelope_statics, _model, check_posture

__all__ = ["WorkspaceScan", "scan_workspace", "rescale_scan", "torque_map", "default_grids"]


@dataclass(frozen=True)
class WorkspaceScan:
    """Result of :func:`scan_workspace`.

    Attributes
    ----------
    ada, kfa, hfa : (na,), (nk,), (nh,) float, the grids [rad] (``hfa`` read as ``postures.hfa_reading``)
    moment_arm_m : (nk,) float, L_a at the KFA grid [m]
    tau_max_Nm : (nk,) float, largest per-leg knee torque over ADA and HFA inside the envelope [N m]
        (NaN where no posture of that KFA is in it, see ``feasible``)
    force_N : (nk,) float, ``tau_max_Nm / moment_arm_m`` [N]
    argmax_pose_rad : (nk, 3) float, (ADA, KFA, HFA) of ``tau_max_Nm`` per KFA [rad]
    feasible : (nk,) bool, some posture of that KFA is inside the envelope
    max_force_N : float, largest required tendon force [N]
    worst_pose_rad : (3,) float, (ADA, KFA, HFA) where it occurs [rad]
    n_balanced : int, number of postures inside the envelope
    payload_kg : float [kg]
    postures : PostureLimits, the envelope
    worst_trunk_inclination_deg : float, trunk inclination from vertical at the worst pose [deg]
    argmax_trunk_inclination_deg : (nk,) float or None, trunk inclination at ``argmax_pose_rad`` per KFA
        [deg] (NaN where not ``feasible``): what :func:`rescale_scan` needs
    """

    ada: np.ndarray
    kfa: np.ndarray
    hfa: np.ndarray
    moment_arm_m: np.ndarray
    tau_max_Nm: np.ndarray
    force_N: np.ndarray
    argmax_pose_rad: np.ndarray
    feasible: np.ndarray
    max_force_N: float
    worst_pose_rad: tuple
    n_balanced: int
    payload_kg: float = field(default=DEFAULT_PAYLOAD_KG)
    postures: PostureLimits | None = None
    worst_trunk_inclination_deg: float = float("nan")
    argmax_trunk_inclination_deg: np.ndarray | None = None

    @property
    def worst_pose_deg(self) -> tuple:
        """(ADA, KFA, HFA) of the maximum force [deg]."""
        return tuple(math.degrees(v) for v in self.worst_pose_rad)


def default_grids(postures=None):
    """The scan grids [rad], 1 deg steps: ADA -40..0 (41), KFA 0..145 (146), HFA from the top of the
    envelope's ``hfa_range_deg`` down to its bottom (125..-15, 141, by default)."""
    lim = posture_limits(postures)
    lo, hi = lim.hfa_range_deg
    n = max(int(round(hi - lo)) + 1, 2)
    return (np.deg2rad(np.linspace(-40.0, 0.0, 41)), np.deg2rad(np.linspace(0.0, 145.0, 146)),
            np.deg2rad(np.linspace(hi, lo, n)))


def _scan_grids(ada, kfa, hfa, postures=None):
    """The three scan grids [rad] (defaults where None), checked 1-D, non-empty and in range."""
    grids = []
    for name, g, d in zip(("ada", "kfa", "hfa"), (ada, kfa, hfa), default_grids(postures)):
        g = d if g is None else np.asarray(g, dtype=float)
        if g.ndim != 1 or g.size == 0:
            raise InputError(f"{name} grid must be a non-empty 1-D array, got shape {g.shape}")
        grids.append(g)
    check_posture(grids[0], 0.0, 0.0)
    check_posture(0.0, grids[1], 0.0)
    check_posture(0.0, 0.0, grids[2])
    return grids


def _envelope_grid(subject, lim, ada_g, kfa_g, hfa_g):
    """(tau, ok, trunk) on the (na, nk, nh) grid of the envelope ``lim``."""
    model = _model(subject, _check_payload(lim.payload_kg))
    _, tau, trunk, ok = _envelope_statics(model, lim, ada_g[:, None, None], kfa_g[None, :, None],
                                          hfa_g[None, None, :])
    return tau, ok, trunk


def scan_workspace(subject: Subject, moment_arm, payload_kg: float | None = None, *, postures=None,
                   ada=None, kfa=None, hfa=None) -> WorkspaceScan:
    """Required tendon force over the posture envelope (section II-B).

    For every (ADA, KFA) of the grid, HFA is swept over the envelope's range;
    only postures inside the envelope (:class:`exodesign.body.postures.PostureLimits`:
    CoP margins, trunk inclination) count. The per-leg knee torque is maximised per
    KFA and divided by the device moment arm: ``F = tau_k / L_a(KFA)``.

    Comparison with the paper (323.9 N at ADA -30, KFA 50, HFA 14 deg, 20 kg; subject
    not described). At the paper's own pose the model gives 23.4 N m per leg for de
    Leva's reference stature at 65 kg (1.741 m), where the paper's 323.9 N x 70.5 mm
    (eq. 6 at 50 deg) is 22.8 N m: the two models agree where the paper looked
    (``bench/bench_human.py``). They differ in where the maximum is. Under the
    ``"extreme"`` envelope (the paper's text taken literally) the maximum sits on the
    heel limit with the knee as far forward as the ankle allows (ADA -40 deg) and the
    trunk reclined far behind the vertical; reading HFA as the trunk inclination, or
    keeping the trunk within the paper's -15 deg of it (``"paper"``), lowers it by about
    22 % (1736 -> 1342 N for the reference man with the paper design's moment arm); the default ``"lifting"`` envelope (trunk not
    reclined, CoP >= 20 % of the foot inside the heel and the toe) lowers it further.
    The paper's maximum at HFA 14 deg puts the CoP near the toes here, so its search
    cannot have reached the heel-limit postures at KFA 60-90 deg. Other choices that
    move the numbers: the heel position under the ankle (``heel_to_ankle_fraction``,
    0.15-0.30 changes the maximum by -5 % to +2 %), one leg vs both (we report one
    leg; a lumped Pinocchio chain gives both legs' torque), the fixed upper-body
    posture and where the payload is held.

    Parameters
    ----------
    subject : Subject
    moment_arm : (nk,) float or callable
        L_a at the KFA grid [m], or a function ``kfa [rad] (nk,) -> (nk,) [m]``; must be > 0.
    payload_kg : float or None, payload in the hands [kg], >= 0; None: the envelope's
    postures : str, PostureLimits or None, the envelope (default ``"lifting"``)
    ada, kfa, hfa : (na,), (nk,), (nh,) float or None, grids [rad]; default :func:`default_grids`

    Returns
    -------
    WorkspaceScan

    Raises
    ------
    InputError
        For a grid angle outside its range, a moment arm of the wrong shape or not > 0, or an
        envelope with no posture on the grid.
    """
    lim = posture_limits(postures, payload_kg=payload_kg)
    ada_g, kfa_g, hfa_g = _scan_grids(ada, kfa, hfa, lim)
    la = moment_arm(kfa_g) if callable(moment_arm) else moment_arm
    la = np.asarray(la, dtype=float)
    if la.shape != kfa_g.shape:
        raise InputError(f"moment_arm has shape {la.shape}, expected {kfa_g.shape} (one value per KFA)")
    bad = ~(la > 0.0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InputError(
            f"moment_arm = {la[i]:g} m at KFA {math.degrees(kfa_g[i]):g} deg is outside the valid range (0, inf) m"
        )
    tau, ok, trunk = _envelope_grid(subject, lim, ada_g, kfa_g, hfa_g)
    tau_m = np.where(ok, tau, -np.inf)
    flat = tau_m.transpose(1, 0, 2).reshape(kfa_g.size, -1)  # (nk, na*nh)
    arg = np.argmax(flat, axis=1)
    best = flat[np.arange(kfa_g.size), arg]
    feasible = np.isfinite(best)
    if not np.any(feasible):
        raise InputError(f"no posture of the grid lies inside the posture envelope {lim.name!r}")
    tau_max = np.where(feasible, best, np.nan)
    ia, ih = np.unravel_index(arg, (ada_g.size, hfa_g.size))
    poses = np.stack([ada_g[ia], kfa_g, hfa_g[ih]], axis=-1)
    trunk_k = np.where(feasible, np.degrees(trunk[ia, np.arange(kfa_g.size), ih]), np.nan)
    return WorkspaceScan(
        ada=ada_g, kfa=kfa_g, hfa=hfa_g, tau_max_Nm=tau_max, argmax_pose_rad=poses, feasible=feasible,
        n_balanced=int(ok.sum()), payload_kg=lim.payload_kg, postures=lim, argmax_trunk_inclination_deg=trunk_k,
        **_force_fields(tau_max, poses, trunk_k, la),
    )


def _force_fields(tau_max, poses, trunk_deg, la) -> dict:
    """The moment arm's fields of a :class:`WorkspaceScan`: the force per KFA, its maximum, and the pose and
    trunk inclination [deg] there, from the per-KFA largest torque, its pose and its trunk inclination."""
    force = tau_max / la
    k = int(np.nanargmax(force))
    return dict(moment_arm_m=la, force_N=force, max_force_N=float(force[k]),
                worst_pose_rad=tuple(float(v) for v in poses[k]), worst_trunk_inclination_deg=float(trunk_deg[k]))


def rescale_scan(scan: WorkspaceScan, moment_arm) -> WorkspaceScan:
    """The scan of the same subject, envelope and grids for another moment arm, without scanning again.

    The largest torque per KFA and its pose do not depend on the moment arm (it divides the torque
    of every posture of one KFA alike), so ``rescale_scan(scan_workspace(s, la0, ...), la)`` equals
    ``scan_workspace(s, la, ...)`` field for field: the force, its maximum and the worst pose follow
    from ``scan.tau_max_Nm / la``. A sizing scans the demand once and reuses it for its design record.

    Parameters
    ----------
    scan : WorkspaceScan, from :func:`scan_workspace` (with ``argmax_trunk_inclination_deg``)
    moment_arm : (nk,) float, L_a at ``scan.kfa`` [m], > 0

    Returns
    -------
    WorkspaceScan

    Raises
    ------
    InputError
        For a moment arm of the wrong shape or not > 0, or a scan without its per-KFA trunk inclination.
    """
    if scan.argmax_trunk_inclination_deg is None:
        raise InputError("scan has no argmax_trunk_inclination_deg (not made by scan_workspace): scan again")
    la = np.asarray(moment_arm, dtype=float)
    if la.shape != scan.kfa.shape or not np.all(la > 0.0):
        raise InputError(f"moment_arm must be {scan.kfa.size} values > 0 [m] (one per KFA), got shape {la.shape}")
    return replace(scan, **_force_fields(scan.tau_max_Nm, scan.argmax_pose_rad, scan.argmax_trunk_inclination_deg, la))


def torque_map(subject: Subject, ada, kfa, hfa=None, payload_kg: float | None = None, *, postures=None):
    """Largest per-leg knee torque over HFA inside the envelope for every (ADA, KFA) [N m].

    Parameters
    ----------
    ada : (na,) float, ankle dorsiflexion [rad]
    kfa : (nk,) float, knee flexion [rad]
    hfa : (nh,) float or None, HFA swept [rad]; default the envelope's range, 1 deg steps
    payload_kg : float or None, payload [kg]; None: the envelope's
    postures : str, PostureLimits or None, the envelope (default ``"lifting"``)

    Returns
    -------
    tau : (na, nk) float [N m], 0 where no posture of the pair is inside the envelope
    balanced : (na, nk) bool, some HFA puts the posture inside the envelope
    """
    lim = posture_limits(postures, payload_kg=payload_kg)
    ada, kfa, hfa = _scan_grids(ada, kfa, hfa, lim)
    tau, ok, _ = _envelope_grid(subject, lim, ada, kfa, hfa)
    best = np.max(np.where(ok, tau, -np.inf), axis=2)
    balanced = np.isfinite(best)
    return np.where(balanced, best, 0.0), balanced
