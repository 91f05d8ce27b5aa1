"""The manifold3d 3.x / 4.x compatibility function, against closed-form solids."""

import math
from importlib.metadata import version

import pytest

from exodesign.manifold_compat import SUPPORTED_MAJORS, cylinder, segments_keyword


@pytest.mark.parametrize("ver, kw", [("3.0.0", "circular_segments"), ("3.5.5", "circular_segments"),
                                     ("4.0.0", "quality"), ("4.2.1", "quality")])
def test_keyword_per_major(ver, kw):
    assert segments_keyword(ver) == kw


@pytest.mark.parametrize("ver", ["2.5.1", "5.0.0"])
def test_unsupported_major_is_refused(ver):
    with pytest.raises(ImportError, match=f"manifold3d {ver} is not supported"):
        segments_keyword(ver)


def test_garbage_version_is_refused():
    with pytest.raises(ValueError, match="not a version string"):
        segments_keyword("dev")


def test_installed_major_is_supported():
    assert int(version("manifold3d").split(".")[0]) in SUPPORTED_MAJORS


@pytest.mark.parametrize("segs", [6, 48])
@pytest.mark.parametrize("center", [False, True])
def test_cylinder_is_the_regular_prism(segs, center):
    """Volume of a regular n-gon prism, n * r^2 sin(2 pi / n) / 2 * h, and its z-extent."""
    h, r = 7.0, 2.5
    c = cylinder(h, r, segs, center=center)
    assert c.num_vert() == 2 * segs
    assert c.volume() == pytest.approx(0.5 * segs * r * r * math.sin(2 * math.pi / segs) * h, rel=1e-9)
    lo, hi = c.bounding_box()[2], c.bounding_box()[5]
    assert (lo, hi) == pytest.approx((-h / 2, h / 2) if center else (0.0, h), abs=1e-12)
