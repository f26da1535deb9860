"""Output directories a user can trust: insthermal never deletes or replaces a file it did not write.

Every OUTDIR holds a manifest (``.insthermal-output``, JSON) of the files insthermal wrote there, each with its
size and modification time. A run writes its whole output set into a hidden staging directory inside OUTDIR,
then renames each file into place; only files of the manifest are ever replaced or removed, and only while they
are still what insthermal wrote (a file a user edited since is theirs). A run that fails or is interrupted
removes its staging directory and leaves the previous outputs as they were; a first run leaves no OUTDIR behind.
An OUTDIR that holds an input of the run (by device and inode: hard links and symbolic links included) is refused
before any work.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import tempfile
from pathlib import Path

__all__ = ["OUTPUT_MARKER", "check_output_dir", "staged_output_dir"]

OUTPUT_MARKER = ".insthermal-output"
"""The manifest's file name in every OUTDIR."""
_STAGING_PREFIX = ".insthermal-staging."
_WALK_LIMIT = 200_000  # entries: an OUTDIR is a run's outputs, not a home directory


def _signature(st):
    return [int(st.st_size), int(st.st_mtime_ns)]


def _read_manifest(p):
    """{relative path: [signatures]} and the directories insthermal made, from OUTDIR ``p``'s manifest.

    A manifest of the earlier format (a line of text; the directory was replaced as a whole, and the marker written
    last) owns the regular files no newer than itself.
    """
    m = p / OUTPUT_MARKER
    try:
        text = m.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{p}: its manifest {OUTPUT_MARKER} cannot be read ({e}); move it away and choose a new "
                         "or empty OUTDIR") from None
    try:
        d = json.loads(text)
    except ValueError:
        d = None
    if d is None:
        limit = m.stat().st_mtime_ns
        files = {}
        for f in _walk(p):
            st = os.lstat(p / f)
            if f != OUTPUT_MARKER and stat.S_ISREG(st.st_mode) and st.st_mtime_ns <= limit:
                files[f] = [_signature(st)]
        return files, []
    ok = (isinstance(d, dict) and d.get("format") == "insthermal-manifest" and isinstance(d.get("files"), dict)
          and isinstance(d.get("dirs", []), list))
    if ok:
        ok = all(isinstance(k, str) and isinstance(v, list) and all(isinstance(s, list) and len(s) == 2 for s in v)
                 for k, v in d["files"].items())
    if not ok:
        raise ValueError(f"{p}: its manifest {OUTPUT_MARKER} is not one insthermal wrote; move it away and choose a "
                         "new or empty OUTDIR")
    for k in list(d["files"]) + list(d.get("dirs", [])):
        if Path(k).is_absolute() or ".." in Path(k).parts:
            raise ValueError(f"{p}: its manifest {OUTPUT_MARKER} names {k!r}, outside the directory; refused")
    return {k: [list(s) for s in v] for k, v in d["files"].items()}, list(d.get("dirs", []))


def _walk(p):
    """Relative paths of everything but directories under ``p`` (symbolic links not followed; staging skipped)."""
    out, n = [], 0
    for root, dirs, files in os.walk(p):
        dirs[:] = [d for d in dirs if not d.startswith(_STAGING_PREFIX)]
        for f in files:
            n += 1
            if n > _WALK_LIMIT:
                raise ValueError(f"{p}: holds more than {_WALK_LIMIT} files; an OUTDIR is one run's outputs — "
                                 "choose a new or empty directory")
            out.append(os.path.relpath(os.path.join(root, f), p))
        # a symbolic link to a directory is listed among dirs but not entered: count it as an entry
        out.extend(os.path.relpath(os.path.join(root, d), p) for d in dirs if os.path.islink(os.path.join(root, d)))
    return out


def _owned(p, files, rel):
    """Whether ``rel`` under ``p`` is still what insthermal wrote (a regular file with a manifest signature)."""
    try:
        st = os.lstat(p / rel)
    except FileNotFoundError:
        return True  # gone: nothing to protect
    return stat.S_ISREG(st.st_mode) and _signature(st) in files.get(rel, [])


def check_output_dir(path, inputs=()):
    """Check before any work that ``path`` can take a command's output set.

    It may be a new directory, an empty one, or one insthermal wrote before (it holds the manifest); a directory
    holding files without a manifest is refused (nothing is written beside a user's own files), and so is one that
    holds any of ``inputs`` (by device and inode).

    Parameters
    ----------
    path : str or path-like
    inputs : sequence of str or path-like
        The run's input files.

    Returns
    -------
    pathlib.Path
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{p}: exists and is not a directory; OUTDIR must be a directory")
    if p.is_symlink() and not p.exists():
        # a dangling link: creating the directory would fail with a bare 'File exists'
        raise ValueError(f"{p}: a symbolic link to {os.readlink(p)!r}, which does not exist; create that directory, "
                         "remove the link or give another OUTDIR")
    if not p.is_dir():
        return p
    entries = _walk(p)
    from insthermal.fileio import _identity

    ids = {_identity(q): str(q) for q in inputs}
    ids.pop(None, None)  # an input that does not exist (yet)
    if ids:
        for rel in entries:
            hit = ids.get(_identity(p / rel))  # (a dangling link has none)
            if hit:
                raise ValueError(f"{p}: OUTDIR holds the input {hit} (as {rel}); choose an output directory that "
                                 "holds none of the run's inputs")
    if entries and not (p / OUTPUT_MARKER).exists():
        raise ValueError(f"{p}: the directory holds files insthermal did not write; choose a new or empty OUTDIR "
                         "(nothing is replaced there)")
    if entries:
        files, _ = _read_manifest(p)
        changed = [f for f in files if not _owned(p, files, f)]
        if changed:
            raise ValueError(f"{p}: {', '.join(sorted(changed)[:5])} changed since insthermal wrote it; it is yours "
                             "now and is not replaced — move it away or choose another OUTDIR")
    return p


class staged_output_dir:
    """Write a set of outputs together: into a staging directory inside OUTDIR, then each file into place.

    Use as ``with staged_output_dir(outdir) as d: ...`` and write into ``d`` (subdirectories allowed). On success
    the new files replace the manifest's files of the same name, the manifest's files the run did not write again
    are removed (each only if still what insthermal wrote), and every other file is left alone. On an exception
    (SIGINT, SIGTERM via the CLI, a full disk) nothing in OUTDIR changes and a first run's OUTDIR is removed.

    Parameters
    ----------
    path : str or path-like
    inputs : sequence of str or path-like
        The run's input files (an OUTDIR holding one is refused).
    """

    def __init__(self, path, inputs=()):
        self.path = check_output_dir(path, inputs)

    def __enter__(self):
        p = self.path
        self.created = not p.exists()
        p.mkdir(parents=True, exist_ok=True)  # mode from the umask, as mkdir(1)
        self.files, self.dirs = _read_manifest(p) if (p / OUTPUT_MARKER).exists() else ({}, [])
        self.tmp = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=p))
        return self.tmp

    def _abandon(self):
        if self.created:
            try:
                self.path.rmdir()  # only if still empty
            except OSError:
                pass

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self._abandon()
            return False
        try:
            self._commit()
        except BaseException:
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise
        return False

    def _commit(self):
        p, tmp = self.path, self.tmp
        new = {}
        new_dirs = []
        for root, dirs, files in os.walk(tmp):
            for d in dirs:
                new_dirs.append(os.path.relpath(os.path.join(root, d), tmp))
            for f in files:
                rel = os.path.relpath(os.path.join(root, f), tmp)
                new[rel] = _signature(os.lstat(tmp / rel))
        foreign = [rel for rel in new if os.path.lexists(p / rel) and rel not in self.files]
        foreign += [d for d in new_dirs if os.path.lexists(p / d) and not (p / d).is_dir()]
        if foreign:
            keep = p / f"insthermal-unsaved-{os.getpid()}"
            os.rename(tmp, keep)
            raise ValueError(f"{p}: {', '.join(sorted(foreign)[:5])} exist(s) and insthermal did not write them; "
                             f"nothing replaced — this run's outputs are in {keep}")
        # the manifest first, with old and new signatures: a crash among the renames leaves every file owned
        both = {rel: self.files.get(rel, []) + ([new[rel]] if rel in new else []) for rel in set(self.files) | set(new)}
        made = [d for d in new_dirs if not (p / d).exists()]
        self._write_manifest(both, sorted(set(self.dirs) | set(made)))
        for d in sorted(new_dirs, key=lambda x: x.count(os.sep)):
            (p / d).mkdir(exist_ok=True)
        for rel in new:
            os.replace(tmp / rel, p / rel)
        for rel in self.files:
            if rel not in new and _owned(p, self.files, rel):
                try:
                    os.unlink(p / rel)
                except FileNotFoundError:
                    pass
        dirs = set(self.dirs) | set(made)
        for d in sorted(dirs, key=lambda x: -x.count(os.sep)):
            if d not in new_dirs:
                try:
                    (p / d).rmdir()  # only if empty: a user's file inside keeps it
                    dirs.discard(d)
                except OSError:
                    pass
        self._write_manifest(new, sorted(dirs))
        shutil.rmtree(tmp, ignore_errors=True)

    def _write_manifest(self, files, dirs):
        from insthermal.fileio import atomic_write

        doc = {"format": "insthermal-manifest", "version": 1,
               "note": "the files insthermal wrote here (size, mtime_ns); only these are replaced by a next run",
               "files": {k: v if isinstance(v[0], list) else [v] for k, v in sorted(files.items()) if v},
               "dirs": dirs}
        text = json.dumps(doc, indent=1)
        atomic_write(self.path / OUTPUT_MARKER, lambda fh: fh.write(text + "\n"))
