"""All-or-nothing outputs: preflight, staging, commit and roll-back, --force on tool-owned files only."""

import pytest

from exodesign.checks import InputError
from exodesign.outputs import STAGING_PREFIX, OutputSet, owned_files, preflight, staged

PATTERNS = (r"element_\d+\.stl", r"preview\.png")


def tree(root):
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


def test_owned_files_match_whole_names_only(tmp_path):
    for n in ("element_1.stl", "element_12.stl", "element_notes.stl", "element_1.stl.bak", "preview.png", "x.png"):
        (tmp_path / n).write_bytes(b"")
    assert [p.name for p in owned_files(tmp_path, PATTERNS)] == ["element_1.stl", "element_12.stl", "preview.png"]
    assert owned_files(tmp_path / "missing", PATTERNS) == []


@pytest.mark.parametrize("case, match", [
    ("file_is_dir", r"/out/d.json is a folder, but a file is expected there"),
    ("parent_is_file", r"/blocker is a file, but .*/blocker/sub/d.json needs a folder there"),
    ("exists", r"/out/d.json exists; pass --force to overwrite it"),
    ("folder_is_file", r"/blocker is a file, but a folder is expected there"),
    ("owned_exist", r"/cad holds files of an earlier run \(element_1.stl\); pass --force"),
    ("owned_is_dir", r"/cad/element_2.stl is a folder, but this tool writes a file of that name"),
])
def test_preflight_names_the_path(tmp_path, case, match):
    (tmp_path / "out").mkdir()
    (tmp_path / "blocker").write_text("x")
    (tmp_path / "cad").mkdir()
    files, folders, force = [tmp_path / "out" / "d.json"], [(tmp_path / "cad", PATTERNS)], False
    if case == "file_is_dir":
        (tmp_path / "out" / "d.json").mkdir()
    elif case == "parent_is_file":
        files = [tmp_path / "blocker" / "sub" / "d.json"]
    elif case == "exists":
        (tmp_path / "out" / "d.json").write_text("{}")
    elif case == "folder_is_file":
        folders = [(tmp_path / "blocker", PATTERNS)]
    elif case == "owned_exist":
        (tmp_path / "cad" / "element_1.stl").write_bytes(b"old")
    elif case == "owned_is_dir":
        (tmp_path / "cad" / "element_2.stl").mkdir()
        force = True
    before = tree(tmp_path)
    with pytest.raises(InputError, match=match):
        preflight(OutputSet(files=files, folders=folders), force=force)
    assert tree(tmp_path) == before  # the probe file of the writability check is gone too


def test_unwritable_location_is_named():
    with pytest.raises(InputError, match=r"/proc is not writable \(needed for /proc/exo/d.json\)"):
        preflight(OutputSet(files=["/proc/exo/d.json"]), force=False)


def test_commit_moves_everything_and_force_removes_only_owned(tmp_path):
    cad = tmp_path / "cad"
    cad.mkdir()
    for n, b in (("element_1.stl", b"old1"), ("element_6.stl", b"old6"), ("element_notes.stl", b"mine")):
        (cad / n).write_bytes(b)
    target = tmp_path / "new" / "deeper" / "d.json"
    outs = OutputSet(files=[target], folders=[(cad, PATTERNS)])
    with staged(outs, force=True) as st:
        st.file(target).write_text("design")
        f = st.folder(cad)
        (f / "element_1.stl").write_bytes(b"new1")
        (f / "preview.png").write_bytes(b"png")
        assert not target.exists() and (cad / "element_1.stl").read_bytes() == b"old1"  # nothing moved yet
    assert target.read_text() == "design"
    assert {p.name: p.read_bytes() for p in cad.iterdir()} == {
        "element_1.stl": b"new1", "preview.png": b"png", "element_notes.stl": b"mine"}  # element_6 was ours
    assert not any(p.name.startswith(STAGING_PREFIX) for p in tmp_path.rglob("*"))
    assert sorted(p.name for p in st.written) == ["d.json", "element_1.stl", "preview.png"]


def test_failure_rolls_back_files_and_created_folders(tmp_path):
    (tmp_path / "keep.json").write_text("old")
    cad = tmp_path / "cad_out" / "x"
    outs = OutputSet(files=[tmp_path / "keep.json", tmp_path / "a" / "b" / "new.json"], folders=[(cad, PATTERNS)])
    before = tree(tmp_path)
    with pytest.raises(RuntimeError, match="stage 3 failed"):
        with staged(outs, force=True) as st:
            st.file(tmp_path / "keep.json").write_text("new")
            st.file(tmp_path / "a" / "b" / "new.json").write_text("new")
            (st.folder(cad) / "element_1.stl").write_bytes(b"x")
            raise RuntimeError("stage 3 failed")
    assert tree(tmp_path) == before


def test_an_output_that_appears_during_the_run_is_not_overwritten(tmp_path):
    target = tmp_path / "d.json"
    with pytest.raises(InputError, match="d.json exists; pass --force"):
        with staged(OutputSet(files=[target]), force=False) as st:
            st.file(target).write_text("ours")
            target.write_text("someone else's")  # e.g. a second run finishing first
    assert target.read_text() == "someone else's"
    assert list(tmp_path.iterdir()) == [target]


def test_undeclared_outputs_are_refused(tmp_path):
    with staged(OutputSet(files=[tmp_path / "a.json"]), force=False) as st:
        with pytest.raises(KeyError, match="not a declared output file"):
            st.file(tmp_path / "b.json")
        with pytest.raises(KeyError, match="not a declared output folder"):
            st.folder(tmp_path / "cad")
    assert list(tmp_path.iterdir()) == []


def test_relative_and_dotdot_targets_name_the_folders_they_look_like(tmp_path, monkeypatch):
    """``--out ..`` is the parent folder, not the working folder; the user's files there are not touched."""
    work = tmp_path / "work"
    work.mkdir()
    for n in (".config", "#draft.txt"):
        (work / n).write_text("mine")
    monkeypatch.chdir(work)
    with staged(OutputSet(folders=[("..", PATTERNS)]), force=False) as st:
        (st.folder("..") / "element_1.stl").write_bytes(b"new")
    assert (tmp_path / "element_1.stl").read_bytes() == b"new"
    assert sorted(p.name for p in work.iterdir()) == ["#draft.txt", ".config"]
    assert not any(p.name.startswith(STAGING_PREFIX) for p in tmp_path.rglob("*"))


def test_the_same_output_twice_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=r"s.png is given twice as an output"):
        preflight(OutputSet(files=["s.png", tmp_path / "s.png"]), force=False)
    with pytest.raises(InputError, match=r"cad is given twice as an output"):
        preflight(OutputSet(files=[tmp_path / "cad"], folders=[("cad", PATTERNS)]), force=True)


def test_staging_happens_inside_the_target_folder(tmp_path):
    """One file system for every final move (a mount point as the output folder works)."""
    cad = tmp_path / "cad"
    with staged(OutputSet(folders=[(cad, PATTERNS)]), force=False) as st:
        f = st.folder(cad)
        assert f.parent.parent == cad and f.parent.name.startswith(STAGING_PREFIX)
        assert f.stat().st_dev == cad.stat().st_dev


def test_a_failed_move_puts_the_old_files_back(tmp_path, monkeypatch):
    import exodesign.outputs as outputs

    cad = tmp_path / "cad"
    cad.mkdir()
    (cad / "element_1.stl").write_bytes(b"old1")
    (cad / "element_2.stl").write_bytes(b"old2")
    before = tree(tmp_path)
    real = outputs.os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if len(calls) == 4:  # two old files moved aside, one new file placed, then the disk fails
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", flaky)
    with pytest.raises(OSError, match="No space left"):
        with staged(OutputSet(folders=[(cad, PATTERNS)]), force=True) as st:
            for n in ("element_1.stl", "element_2.stl", "preview.png"):
                (st.folder(cad) / n).write_bytes(b"new")
    monkeypatch.setattr(outputs.os, "replace", real)
    assert tree(tmp_path) == before
