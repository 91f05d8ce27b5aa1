"""The part checks from mesh arrays (what ``exodesign fit``'s report helper measures for the kit helper)."""

import math
import pickle

import numpy as np
import pytest

from exodesign.fabrication.part_checks import check_part, check_posed_arrays, part_figures, posed_arrays
from exodesign.fabrication.printability import print_pose

ELEMENTS = ["element_1", "element_3", "element_5"]


@pytest.mark.parametrize("name", ELEMENTS)
def test_the_arrays_are_the_posed_mesh_and_measure_as_it_does(paper_chain_kit, name):
    """The arrays hold the print-pose mesh exactly (vertices bit for bit, the same triangles as vertex sets); the
    rebuilt solid measures as the original does, to float rounding (triangle order moves sums in the last digit)."""
    kit = paper_chain_kit
    posed, _ = print_pose(kit.parts[name][0], kit.down[name])
    v, f = pickle.loads(pickle.dumps(posed_arrays(kit, [name])))[name]
    m = posed.to_mesh64()
    v0, f0 = np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts)
    assert v.dtype == np.float64 and f.dtype == np.uint64 and np.array_equal(v, v0) and np.array_equal(f, f0)
    rebuilt = check_posed_arrays(kit.print_profile, {name: (v, f)})[name]
    direct = part_figures(kit.print_profile, posed)
    assert rebuilt.keys() == direct.keys()
    for key, a in direct.items():
        b = rebuilt[key]
        if isinstance(a, float):
            assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-9), (key, a, b)
        elif key == "bbox_mm":
            assert np.allclose(a, b, rtol=0, atol=1e-12), (a, b)
        else:
            assert a == b, (key, a, b)
    # check_part measures the rebuilt mesh: the same floats as a helper computing from the arrays
    assert check_part(kit, name) == rebuilt
    # and what it measures is the part: its volume against the solid's own (manifold3d's, no trimesh)
    assert math.isclose(rebuilt["volume_mm3"], posed.volume(), rel_tol=1e-6)


def test_arrays_that_make_no_solid_are_refused_with_the_part_named(paper_chain_kit):
    kit = paper_chain_kit
    v, f = posed_arrays(kit, ["element_2"])["element_2"]
    with pytest.raises(ValueError, match=r"part element_2: its mesh arrays do not make a manifold"):
        check_posed_arrays(kit.print_profile, {"element_2": (v, f[:-1])})  # one triangle short: a hole
