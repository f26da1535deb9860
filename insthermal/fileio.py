"""File I/O: the CSV column contracts, atomic writes, output checks and output directories.

Reading a CSV is :mod:`insthermal.csvread` (its names are re-exported here).

Every file insthermal writes goes through a temporary file beside its target and a rename (all or nothing);
an output set goes through :class:`staged_output_dir`.
"""

from __future__ import annotations

import csv
import io
import os

import numpy as np

from insthermal.csvread import (  # noqa: F401  (re-exported: the reader lived here before the split)
    _count_block,
    _csv_rows,
    _data_lines,
    _locate_bad_field,
    _open_text,
    _parse_header,
    _shown,
    read_table_csv,
)

__all__ = ["GYRO_COLUMNS", "REQUIRED_COLUMNS", "NAV_COLUMNS", "POSITION_COLUMNS", "VELOCITY_COLUMNS",
           "ZUPT_COLUMNS", "TIME_FORMATS", "read_table_csv", "check_outputs", "atomic_write", "write_columns_csv",
           "write_json", "rewrite_record_csv", "parse_column_map"]


GYRO_COLUMNS = ("gyro_x", "gyro_y", "gyro_z")


REQUIRED_COLUMNS = ("time_s", "temperature_c") + GYRO_COLUMNS


NAV_COLUMNS = ("time_s",) + GYRO_COLUMNS + ("accel_x", "accel_y", "accel_z")
"""Required columns of a navigation record CSV (``temperature_c`` is optional)."""


POSITION_COLUMNS = ("time_s", "latitude_deg", "longitude_deg", "height_m")


VELOCITY_COLUMNS = ("time_s", "v_north_mps", "v_east_mps", "v_down_mps")


ZUPT_COLUMNS = ("start_s", "end_s")


def _umask():
    """The process's umask (read by setting and restoring it: there is no other portable way)."""
    m = os.umask(0o022)
    os.umask(m)
    return m


def file_mode():
    """The mode a new regular file gets under the process's umask (what ``open`` would give it)."""
    return 0o666 & ~_umask()


def _identity(path):
    """(device, inode) of an existing file (symbolic links followed), or None."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def check_outputs(outputs, inputs, files=()):
    """Refuse, before any work, an output path that is one of the inputs and a file output that cannot be
    written where it is asked for.

    An output is the input when it is the same file once resolved, or the same file by device and inode (a hard
    link, a bind mount).

    Parameters
    ----------
    outputs, inputs : sequence of str or path-like
    files : sequence of (str or path-like, str)
        File outputs with the option that names them (e.g. ``("field.json", "--recalibrate")``): each must not be
        an existing directory or a special file (a device, a pipe: it would be replaced by a regular file), and
        its directory must exist and be writable (found out after an hour's run, the run was lost).
    """
    import stat
    from pathlib import Path

    for f, flag in files:
        q = Path(f)
        d = q.parent if str(q.parent) else Path(".")
        if q.is_dir():
            raise ValueError(f"{flag} {f}: is a directory; give a file name")
        if q.exists() and not stat.S_ISREG(os.stat(q).st_mode):
            raise ValueError(f"{flag} {f}: is not a regular file (a device or a pipe); give a file name")
        if not d.is_dir():
            raise ValueError(f"{flag} {f}: the directory {d} does not exist")
        if not os.access(d, os.W_OK):
            raise ValueError(f"{flag} {f}: the directory {d} is not writable")

    ins, ids = {}, {}
    for p in inputs:
        q = Path(p)
        if q.exists():
            ins[os.path.realpath(q)] = str(p)
            ids[_identity(q)] = str(p)
    for o in outputs:
        r = os.path.realpath(Path(o))
        same = ins.get(r) or ids.get(_identity(o))
        if same:
            raise ValueError(f"{o}: the output would overwrite the input {same}; choose another output path")


def atomic_write(path, write):
    """Write a file through a temporary file beside it, fsync, then rename (all or nothing).

    The file gets the mode ``open`` would give it under the umask (a temporary file is created 0600).
    An existing special file (a device, a pipe) is never replaced; a symbolic link is written through to its
    target, as ``open`` would (a link whose target's directory does not exist is refused).

    Parameters
    ----------
    path : str or path-like
    write : callable
        ``write(fh)`` writes the content to a text file handle.
    """
    import stat
    import tempfile
    from pathlib import Path

    p = Path(path)
    if p.is_symlink():
        # -o given as a link: its target is the file meant (replacing the link by a regular file would leave the
        # target stale and the link gone); a link to nowhere is named, not followed into a new path
        target = Path(os.path.realpath(p))
        if not target.parent.is_dir():
            raise ValueError(f"{p}: a symbolic link to {os.readlink(p)!r}, whose directory does not exist; nothing "
                             "written")
        p = target
    if p.exists() and not stat.S_ISREG(os.stat(p).st_mode):
        raise ValueError(f"{p}: is not a regular file (a device, a pipe or a directory); nothing written")
    d = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=d)
    try:
        os.fchmod(fd, file_mode())
        with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def read_toml(path, label):
    """A TOML file as a dict: UTF-8 with or without a byte-order mark; another encoding is named with the byte and
    its line, and a syntax error with TOML's own message (``label`` begins each message: the file, the option)."""
    import tomllib

    try:
        raw = open(path, "rb").read()
    except OSError as e:
        raise ValueError(f"{label}: cannot read ({e.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw[:e.start].count(b"\n") + 1
        raise ValueError(f"{label}: not UTF-8 (byte 0x{raw[e.start]:02x} on line {line}; a Latin-1 or Windows-1252 "
                         "file? TOML files are UTF-8: save it as UTF-8)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{label}: not valid TOML ({e})") from None


_WRITE_ROWS = 65536
"""Rows :func:`write_columns_csv` formats at a time."""


def write_columns_csv(path, cols, fmt="%.17g", units=None):
    """Write a dict of equal-length (K,) arrays as a CSV (atomically), every value finite or NaN.

    Parameters
    ----------
    path : str or path-like
    cols : dict of str → ndarray, shape (K,)
    fmt : str
        printf format of the numbers (default: round-trip exact).
    units : dict, optional
        The units of its sensor columns (``gyro``, ``accel``), written beside it (:func:`write_units`) so that a
        reader cannot take them for others.
    """
    names = list(cols)
    arrs = [np.asarray(cols[n], dtype=float) for n in names]
    for n, c in zip(names, arrs, strict=True):
        if c.shape != arrs[0].shape or c.ndim != 1:
            raise ValueError(f"{path}: column {n} has shape {c.shape}, not that of {names[0]} "
                             f"({arrs[0].shape}); nothing written")
        if np.isinf(c).any():
            raise ValueError(f"{path}: column {n} holds infinite values; nothing written")

    def w(fh):
        fh.write(",".join(names) + "\n")
        # the rows a block at a time: a day's solution (864,000 rows × 37 columns) stacked whole was a 256 MB copy
        # on top of its columns, the peak of a day-long navigate
        for r0 in range(0, arrs[0].shape[0] if arrs else 0, _WRITE_ROWS):
            np.savetxt(fh, np.column_stack([c[r0:r0 + _WRITE_ROWS] for c in arrs]), fmt=fmt, delimiter=",")

    atomic_write(path, w)
    if units:
        from insthermal.fileunits import write_units

        write_units(path, **units)


def write_json(path, obj):
    """Write JSON atomically; non-finite numbers are refused (JSON has none)."""
    import json

    def clean(v, where):
        if isinstance(v, dict):
            return {k: clean(x, f"{where}.{k}") for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x, where) for x in v]
        if isinstance(v, float | np.floating):
            if np.isinf(v):
                raise ValueError(f"{path}: {where.lstrip('.')} is infinite; nothing written")
            return None if np.isnan(v) else float(v)
        if isinstance(v, np.integer):
            return int(v)
        return v

    text = json.dumps(clean(obj, ""), indent=1, allow_nan=False)
    atomic_write(path, lambda fh: fh.write(text + "\n"))


def _spec(v):
    return "%.15g" if np.asarray(v).dtype.kind == "f" else "%d"


def _rewrite_chunk(bodies, kp, rep_vals, add_vals, layout):
    """The output text of one chunk of data lines (a top-level function: it runs in worker processes too)."""
    nk = int(np.count_nonzero(kp))
    sep, ending, nfield = layout["sep"], layout["ending"], layout["nfield"]
    fmt_r, fmt_a = ",".join(layout["spec_r"]), ",".join(layout["spec_a"])

    def rows(fmt, arrays):
        if not arrays:
            return [""] * nk
        return [fmt % t for t in zip(*(v.tolist() for v in arrays), strict=True)]

    tails = rows(fmt_a, add_vals)
    cols = layout["cols"]
    if layout["contiguous"]:
        rtx = rows(fmt_r, rep_vals)
        c0, c1 = cols[0], cols[-1] + 1
    else:
        rc = [(c, list(map(sp.__mod__, v.tolist()))) for c, v, sp in zip(cols, rep_vals, layout["spec_r"],
                                                                           strict=True)]
    buf = []
    jj = 0
    for body, k in zip(bodies, kp.tolist(), strict=True):
        if not k:
            continue
        fields = body.split(",")
        quoted = len(fields) != nfield and '"' in body
        if quoted:
            # a quoted field with a comma inside: the only case a plain split gets wrong
            fields = next(_csv_rows([body], "a carried row"))
        if layout["contiguous"] and not quoted:
            fields[c0:c1] = [rtx[jj]]
        elif layout["contiguous"]:
            fields[c0:c1] = rtx[jj].split(",")
        else:
            for c, vals in rc:
                fields[c] = vals[jj]
        if quoted:
            sio = io.StringIO()
            csv.writer(sio, lineterminator="").writerow(fields)
            buf.append(sio.getvalue() + sep + tails[jj])
        else:
            buf.append(",".join(fields) + sep + tails[jj])
        jj += 1
    return ending.join(buf) + ending if buf else ""


def rewrite_record_csv(src, dst, keep, replace, added):
    """Copy a record CSV line by line, replacing some columns' numbers and appending columns.

    Every field of a column not in ``replace`` is carried byte for byte (time stamps included);
    replaced and added numbers are written in the shortest form that reads back to the same
    double. The copy goes through a temporary file beside ``dst`` (all or nothing).

    Parameters
    ----------
    src, dst : str or path-like
    keep : ndarray of bool, shape (N,)
        Which data rows (non-blank lines after the header, in order) are written.
    replace : dict of str → ndarray, shape (K,)
        New values of existing columns, K = keep.sum().
    added : dict of str → ndarray, shape (K,)
        Columns appended after the existing ones (integers are written as integers).
    """
    name = str(src)
    keep = np.asarray(keep, dtype=bool)
    K = int(keep.sum())
    with _open_text(src, name) as fh:
        header_line = fh.readline()
        header = _parse_header(header_line, name)
        # a column to append that exists already (a record compensated before) is replaced in place
        replace = dict(replace)
        for k in [k for k in added if k in header]:
            replace[k] = added[k]
        added = {k: v for k, v in added.items() if k not in header}
        idx = {c: header.index(c) for c in replace}
        for k, v in list(replace.items()) + list(added.items()):
            if len(v) != K:
                raise ValueError(f"{k}: {len(v)} values for {K} rows")
        # numbers → text a chunk at a time (bounded memory), a row's numbers in one %-format (the fastest
        # formatting Python has); 15 significant digits: every decimal of ≤ 15 digits comes back as written
        rep = sorted(((idx[c], np.asarray(v)) for c, v in replace.items()), key=lambda x: x[0])
        add = [np.asarray(v) for v in added.values()]
        cols_r = [c for c, _ in rep]
        layout = {"cols": cols_r, "nfield": len(header), "sep": "," if added else "",
                  "contiguous": bool(rep) and cols_r == list(range(cols_r[0], cols_r[0] + len(cols_r))),
                  "spec_r": [_spec(v) for _, v in rep], "spec_a": [_spec(v) for v in add]}
        sep = layout["sep"]
        ending = "\r\n" if header_line.endswith("\r\n") else "\n"
        layout["ending"] = ending
        # the formatting is the work: on a large file, two processes format the chunks in turn
        pool = None
        if K > 1_000_000 and (os.cpu_count() or 1) > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            pool = ProcessPoolExecutor(max_workers=min(2, os.cpu_count()),
                                       mp_context=multiprocessing.get_context("spawn"))

        def write(out):
            import itertools
            from collections import deque

            out.write("".join(fh.preamble))  # its comment and units lines, byte for byte
            out.write(header_line.rstrip("\r\n") + sep + ",".join(added) + ending)
            i = j = 0
            pending = deque()
            while True:
                chunk = list(itertools.islice(fh, 200_000))
                if not chunk:
                    break
                bodies = [x.rstrip("\r\n") for x in chunk]
                bodies = [x for x in bodies if x.strip()]
                if i + len(bodies) > keep.size:
                    raise ValueError(f"{name}: more data rows than were read; the file changed while being read")
                kp = keep[i:i + len(bodies)]
                nk = int(kp.sum())
                args = (bodies, kp, [v[j:j + nk] for _, v in rep], [v[j:j + nk] for v in add], layout)
                if pool is None:
                    out.write(_rewrite_chunk(*args))
                else:
                    pending.append(pool.submit(_rewrite_chunk, *args))
                    while len(pending) > 3:  # bounded memory: at most a few chunks in flight
                        out.write(pending.popleft().result())
                i += len(bodies)
                j += nk
            while pending:
                out.write(pending.popleft().result())
            if j != K:
                raise ValueError(f"{name}: {j} data rows written, {K} expected; the file changed while being read")

        try:
            atomic_write(dst, write)
        finally:
            if pool is not None:
                pool.shutdown(cancel_futures=True)
        return


def parse_column_map(text):
    """``time=t,temperature=T_imu,gyro_x=wx`` → {contract name: file name} (``time``/``temperature`` accepted)."""
    alias = {"time": "time_s", "temperature": "temperature_c", "temp": "temperature_c"}
    known = set(REQUIRED_COLUMNS) | set(NAV_COLUMNS) | set(POSITION_COLUMNS) | set(VELOCITY_COLUMNS)
    out = {}
    if not text:
        return out
    for part in str(text).split(","):
        if "=" not in part:
            raise ValueError(f"--columns: {part!r} is not NAME=FILE_COLUMN (e.g. time=t,gyro_x=wx)")
        k, v = (x.strip() for x in part.split("=", 1))
        k = alias.get(k, k)
        if k not in known:
            raise ValueError(f"--columns: unknown column {k!r}; expected one of {', '.join(sorted(known))}")
        if not v:
            raise ValueError(f"--columns: no file column given for {k}")
        out[k] = v
    return out


TIME_FORMATS = ("s", "ms", "iso")


def _read_time_column(path, header, name, time_format, columns=None):
    """The ``time_s`` column as seconds: numbers in s or ms, or ISO-8601 stamps (seconds since 1970, UTC)."""
    if time_format not in TIME_FORMATS:
        raise ValueError(f"--time-format: unknown {time_format!r}; expected one of {', '.join(TIME_FORMATS)}")
    fname = (columns or {}).get("time_s", "time_s")
    i = [h.strip().strip('"') for h in header].index(fname)
    with _open_text(path, name) as fh:
        fh.readline()
        raw = np.loadtxt(fh, delimiter=",", usecols=[i], dtype=str, comments=None, ndmin=1)
    raw = np.char.strip(np.char.strip(raw), '"')
    try:
        stamps = raw.astype("datetime64[ns]")
    except ValueError as e:
        bad = next((k for k, x in enumerate(raw) if not _is_iso(x)), 0)
        raise ValueError(f"{name}: row {bad + 2}, column {fname}: not an ISO-8601 time stamp: {raw[bad]!r} "
                         f"({e})") from None
    if np.isnat(stamps).any():
        k = int(np.flatnonzero(np.isnat(stamps))[0])
        raise ValueError(f"{name}: row {k + 2}, column {fname}: empty time stamp")
    return (stamps - np.datetime64("1970-01-01T00:00:00", "ns")).astype(np.int64) / 1e9


def _is_iso(x):
    try:
        np.datetime64(x)
        return True
    except ValueError:
        return False


def _header_of(path, name):
    with _open_text(path, name) as fh:
        return _parse_header(fh.readline(), name)
