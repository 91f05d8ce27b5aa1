"""The part checks from mesh arrays (what ``exodesign fit``'s report helper measures for the kit helper)."""

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from exodesign.fabrication.part_checks import check_part, check_posed_arrays, part_figures, pose_part, posed_arrays

ELEMENTS = ["element_1_zpos", "element_2_zneg", "element_5_zneg"]  # an outer and an inner link's halves


@pytest.mark.parametrize("name", ELEMENTS)
def test_the_arrays_are_the_posed_mesh_and_measure_as_it_does(paper_chain_kit, name):
    """The arrays hold the print-pose mesh exactly (vertices bit for bit, the same triangles as vertex sets); the
    rebuilt solid measures as the original does, to float rounding (triangle order moves sums in the last digit)."""
    kit = paper_chain_kit
    posed, _ = pose_part(kit, name)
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
    v, f = posed_arrays(kit, ["element_2_zpos"])["element_2_zpos"]
    with pytest.raises(ValueError, match=r"part element_2_zpos: its mesh arrays do not make a manifold"):
        check_posed_arrays(kit.print_profile, {"element_2_zpos": (v, f[:-1])})  # one triangle short: a hole


def _failing_helper(kit, names):
    """A ``check_kit`` helper whose figures never come: its ``wait`` raises (the other process failed)."""
    def wait():
        raise RuntimeError("the part checks' helper failed")

    return wait


def test_a_helper_failing_after_the_part_files_leaves_none_of_them(reference_design, tmp_path, monkeypatch):
    """``export_kit`` writes the part files while a helper measures the elements: when the helper then fails, the files
    it wrote go again (all or none), the user's own file in the folder stays, and a folder it made goes."""
    from exodesign.fabrication import ChainGeometry, export_kit

    geo = ChainGeometry(n_elements=3)
    mine = tmp_path / "theirs"
    mine.mkdir()
    (mine / "notes.txt").write_text("the user's")
    import exodesign.design as design_mod

    real, written = design_mod.atomic_write, []

    def spy(path, data, **kw):
        written.append(path)
        return real(path, data, **kw)

    monkeypatch.setattr(design_mod, "atomic_write", spy)  # export_kit imports it at call time
    for out in (mine, tmp_path / "new"):
        written.clear()
        with pytest.raises(RuntimeError, match=r"the part checks' helper failed"):
            export_kit(reference_design, out, geometry=geo, sweep=False, helper=_failing_helper)
        assert len(written) >= 7, written  # the part files were written before the helper failed
        assert not any(Path(p).exists() for p in written)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["theirs"]
    assert [p.name for p in mine.iterdir()] == ["notes.txt"] and (mine / "notes.txt").read_text() == "the user's"
