"""All-or-nothing outputs: check every target first, write into staging, move into place at the end.

A command declares what it will write as an :class:`OutputSet`: single files
(a design JSON, a report PNG) and *folders* of tool-owned files (the meshes of
a design, matched by regular expressions such as ``element_\\d+\\.stl``).
:func:`preflight` checks every location before any work and raises an
:class:`~exodesign.checks.InputError` naming the path: a file where a folder is
expected, a folder where a file is expected, a folder that cannot be written,
an existing output without ``force``. :func:`staged` then yields a
:class:`Stage`: the command writes each output to ``stage.file(target)`` or
into ``stage.folder(target_dir)``, temporary folders beside the targets. Only
when the ``with`` block ends without an exception are the files moved into
place (one ``os.replace`` each); on any exception every staged file and every
folder this run created is removed, so nothing new and nothing changed is left.

Every staging folder lies in the folder its files end up in (a file's parent, or
the output folder itself), so each final move is a rename on one file system:
an output folder that is a mount point or a USB drive's root works, and the
writability that :func:`preflight` checks is where the staging happens. Files
replaced under ``force`` are first moved aside into the staging folder and put
back if any later move fails. Paths are made absolute first: ``--out ..`` and
``--out ./x`` name the folders they look like, and the same file given twice
is refused.

With ``force``, a folder's earlier tool-owned files (those matching its
patterns) are removed before the new ones move in, so a re-export with fewer
elements leaves no stale ``element_6.stl``; a file that matches no pattern
(``element_notes.stl``) is never touched.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from .checks import InputError

__all__ = ["OutputSet", "Stage", "preflight", "staged", "owned_files", "STAGING_PREFIX"]

#: Name prefix of the temporary staging folders (hidden; removed on success and on failure).
STAGING_PREFIX = ".exodesign-staging-"


@dataclass(frozen=True)
class OutputSet:
    """What one command run writes.

    Attributes
    ----------
    files : tuple of Path, single output files (absolute)
    folders : tuple of (Path, tuple of str), output folders (absolute) and the regular expressions
        (full match on the file name) of the files the tool writes there
    """

    files: tuple = ()
    folders: tuple = field(default=())

    def __post_init__(self):
        object.__setattr__(self, "files", tuple(_absolute(p) for p in self.files))
        object.__setattr__(self, "folders", tuple((_absolute(d), tuple(pats)) for d, pats in self.folders))


def _absolute(p) -> Path:
    """``p`` as an absolute, normalised path (``..`` and ``.`` resolved lexically, symlinks kept)."""
    return Path(os.path.abspath(os.fspath(p)))


def owned_files(folder, patterns) -> list[Path]:
    """Entries of ``folder`` whose names fully match one of ``patterns`` (sorted; [] if no folder)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    rx = [re.compile(p) for p in patterns]
    return sorted(p for p in folder.iterdir() if any(r.fullmatch(p.name) for r in rx))


def _existing_ancestor(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_writable_location(folder: Path, what: Path) -> None:
    """The folder ``folder`` (to be created if missing) can hold new files."""
    anc = _existing_ancestor(folder)
    if not anc.is_dir():
        raise InputError(f"{anc} is a file, but {what} needs a folder there")
    try:  # a real probe: permissions, read-only mounts and root all answer the same way
        with tempfile.TemporaryFile(dir=anc, prefix=STAGING_PREFIX):
            pass
    except OSError as exc:
        raise InputError(f"{anc} is not writable (needed for {what}): {exc.strerror}") from None


def preflight(outputs: OutputSet, *, force: bool) -> None:
    """Check every output location before any work; raise :class:`InputError` naming the path.

    Parameters
    ----------
    outputs : OutputSet
    force : bool, existing outputs may be replaced (``--force``)
    """
    seen = {}
    for f in outputs.files:
        if f in seen:
            raise InputError(f"{f} is given twice as an output ({seen[f]} and again); give two different paths")
        seen[f] = "a file"
    for d, _ in outputs.folders:
        if d in seen:
            raise InputError(f"{d} is given twice as an output ({seen[d]} and a folder)")
        seen[d] = "a folder"
    for f in outputs.files:
        if f.is_dir():
            raise InputError(f"{f} is a folder, but a file is expected there")
        if f.exists() and not force:
            raise InputError(f"{f} exists; pass --force to overwrite it")
        _check_writable_location(f.parent, f)
    for d, pats in outputs.folders:
        if d.exists() and not d.is_dir():
            raise InputError(f"{d} is a file, but a folder is expected there")
        _check_writable_location(d, d)
        mine = owned_files(d, pats)
        for p in mine:
            if not p.is_file():
                raise InputError(f"{p} is a folder, but this tool writes a file of that name")
        if mine and not force:
            shown = ", ".join(p.name for p in mine[:3]) + (", ..." if len(mine) > 3 else "")
            raise InputError(f"{d} holds files of an earlier run ({shown}); pass --force to replace them")


class Stage:
    """Staging locations of one run; see :func:`staged`."""

    def __init__(self, outputs: OutputSet, force: bool):
        self._outputs = outputs
        self._force = force
        self._created: list[Path] = []  # folders this run created (removed again on failure)
        self._tmp: dict[Path, Path] = {}  # folder the files end up in -> its staging folder (inside it)
        self.written: list[Path] = []  # the files moved into place, after a successful run

    def _staging_dir(self, home: Path) -> Path:
        """The staging folder inside ``home`` (created, with ``home`` and its missing parents, on first use)."""
        if home not in self._tmp:
            missing = []
            p = home
            while not p.exists():
                missing.append(p)
                p = p.parent
            for m in reversed(missing):
                m.mkdir()
                self._created.append(m)
            self._tmp[home] = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=home))
        return self._tmp[home]

    def file(self, target) -> Path:
        """Where to write the declared output file ``target`` during the run."""
        target = _absolute(target)
        if target not in self._outputs.files:
            raise KeyError(f"{target} is not a declared output file")
        return self._staging_dir(target.parent) / target.name

    def folder(self, target_dir) -> Path:
        """The (empty) staging folder whose files become the declared output folder ``target_dir``'s."""
        target_dir = _absolute(target_dir)
        if target_dir not in [d for d, _ in self._outputs.folders]:
            raise KeyError(f"{target_dir} is not a declared output folder")
        out = self._staging_dir(target_dir) / "new"
        out.mkdir(exist_ok=True)
        return out

    def _moves(self) -> list:
        """(staged file, final path, tool-owned files to replace) of the whole run."""
        moves = []
        for d, pats in self._outputs.folders:
            src = self._tmp[d] / "new" if d in self._tmp else None
            if src is None or not src.is_dir():
                continue  # the command wrote nothing there
            old = owned_files(d, pats) if self._force else []
            moves.append((sorted(src.iterdir()), d, old))
        for f in self._outputs.files:
            src = self._tmp.get(f.parent)
            if src is not None and (src / f.name).exists():
                moves.append(([src / f.name], f.parent, [f] if f.exists() else []))
        return moves

    def _commit(self) -> list[Path]:
        aside, placed = [], []  # (moved-aside path, original path); final paths placed
        try:
            for files, home, old in self._moves():
                trash = self._tmp[home] / "old"
                trash.mkdir(exist_ok=True)
                for o in old:
                    os.replace(o, trash / o.name)
                    aside.append((trash / o.name, o))
                for f in files:
                    dst = home / f.name
                    os.replace(f, dst)
                    placed.append(dst)
        except BaseException:
            for p in placed:  # undo: the new files out, the old ones back
                try:
                    p.unlink()
                except OSError:
                    pass
            for a, o in aside:
                try:
                    os.replace(a, o)
                except OSError:
                    pass
            raise
        return placed

    def _cleanup(self, failed: bool) -> None:
        for t in self._tmp.values():
            shutil.rmtree(t, ignore_errors=True)
        if failed:
            for d in reversed(self._created):
                try:
                    d.rmdir()  # only if empty: a folder that now holds someone else's file stays
                except OSError:
                    pass


@contextmanager
def staged(outputs: OutputSet, *, force: bool):
    """Check the outputs (:func:`preflight`), then yield a :class:`Stage`; commit only on success.

    Examples
    --------
    >>> with staged(OutputSet(files=[json_path]), force=False) as st:   # doctest: +SKIP
    ...     st.file(json_path).write_text(text)
    """
    preflight(outputs, force=force)
    stage = Stage(outputs, force)
    try:
        yield stage
        _check_nothing_appeared(outputs, stage, force)
        stage.written = stage._commit()
    except BaseException:
        stage._cleanup(failed=True)
        raise
    stage._cleanup(failed=False)


def _check_nothing_appeared(outputs: OutputSet, stage: Stage, force: bool) -> None:
    """Before the moves: no output appeared during the run (another run, the user), unless ``force``."""
    if force:
        return
    for f in outputs.files:
        if f.exists():
            raise InputError(f"{f} exists; pass --force to overwrite it")
    for d, pats in outputs.folders:
        mine = owned_files(d, pats)
        if mine:
            raise InputError(f"{d} holds files of an earlier run ({mine[0].name}); pass --force to replace them")
