"""The one place where manifold3d's supported majors differ (3.x and 4.x).

manifold3d 4.0 renamed the ``circular_segments`` keyword of its round
constructors to ``quality``; everything else exodesign uses is the same in
both majors. Keep every version-dependent call here.
"""

from __future__ import annotations

from importlib.metadata import version as _dist_version

__all__ = ["SUPPORTED_MAJORS", "segments_keyword", "cylinder"]

SUPPORTED_MAJORS = (3, 4)  # the keyword of both; the kit needs 4.x (3.5 builds non-watertight mounts): pyproject >=4.0,<5


def segments_keyword(version: str) -> str:
    """The keyword of manifold3d's round constructors that sets the segment count.

    Parameters
    ----------
    version : str
        A manifold3d version string, e.g. ``"3.5.5"`` or ``"4.0.0"``.

    Returns
    -------
    str
        ``"circular_segments"`` for 3.x, ``"quality"`` for 4.x.
    """
    try:
        major = int(str(version).split(".")[0])
    except ValueError:
        raise ValueError(f"manifold3d version {version!r} is not a version string") from None
    if major not in SUPPORTED_MAJORS:
        raise ImportError(f"manifold3d {version} is not supported: exodesign needs manifold3d 3.x or 4.x")
    return "circular_segments" if major == 3 else "quality"


def cylinder(height: float, radius: float, segments: int, center: bool = False):
    """A ``manifold3d.Manifold`` cylinder along +z, in whatever unit the caller builds in.

    Parameters
    ----------
    height : float
        Length along z (> 0).
    radius : float
        Radius (> 0).
    segments : int
        Number of sides of the polygon around the axis.
    center : bool
        Centre the cylinder on the origin in z (else it spans 0..height).
    """
    from manifold3d import Manifold

    kw = {segments_keyword(_dist_version("manifold3d")): int(segments)}
    return Manifold.cylinder(float(height), float(radius), -1.0, center=bool(center), **kw)
