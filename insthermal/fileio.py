"""File I/O: the CSV column contracts, fast CSV reading, atomic writes, output checks and output directories.

Every file insthermal writes goes through a temporary file beside its target and a rename (all or nothing);
an output set goes through :class:`staged_output_dir`.
"""

from __future__ import annotations

import csv
import io
import os
import warnings

import numpy as np
from numba import njit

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


def _open_text(path, name):
    """Open a CSV as UTF-8 text (a UTF-8 byte-order mark is accepted); other encodings are named."""
    try:
        fh = open(path, newline="", encoding="utf-8-sig")
        head = fh.read(1 << 16)
        fh.seek(0)
    except UnicodeDecodeError as e:
        raise ValueError(f"{name}: not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start}); "
                         "save it as UTF-8") from None
    if "\x00" in head:
        raise ValueError(f"{name}: not a text CSV (NUL bytes; UTF-16 or binary?); save it as UTF-8")
    # comment lines before the header (a logger's notes, the units line insthermal writes): kept aside, and the
    # file positioned at the header
    fh.preamble = []
    while True:
        pos = fh.tell()
        line = fh.readline()
        if not line.startswith("#"):
            fh.seek(pos)
            break
        fh.preamble.append(line)
    return fh


def _parse_header(line, name):
    header = [h.strip().strip('"').strip() for h in line.rstrip("\r\n").split(",")]
    if not line.strip():
        raise ValueError(f"{name}: empty file, expected a header row")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise ValueError(f"{name}: duplicate column name(s) {', '.join(dup)}")
    return header


def _csv_rows(lines, name):
    """csv.reader over ``lines`` with no field-length limit (csv's is 131,072 characters: a carried text column
    is carried whatever its length), its errors (a NUL byte) said as bad input naming the file and the line."""
    old = csv.field_size_limit(2**31 - 1)
    try:
        reader = csv.reader(lines)
        while True:
            try:
                yield next(reader)
            except StopIteration:
                return
            except csv.Error as e:
                raise ValueError(f"{name}: line {reader.line_num}: not a CSV row ({e})") from None
    finally:
        csv.field_size_limit(old)


def _shown(text, n=40):
    """``text`` as a message quotes it: its repr, cut to about n characters with its length said."""
    return repr(text) if len(text) <= n else f"{text[:n]!r}… ({len(text):,} characters)"


@njit(cache=True)
def _count_block(b, want, skip, state):
    """Commas per line over the bytes ``b``; ``state`` = [line, commas and length of the line so far(, the
    non-blank lines after the first ``skip``)] carried between blocks. True at the first line after the first
    ``skip`` with other than ``want`` commas (a blank line has none and passes)."""
    line, commas, length = state[0], state[1], state[2]
    rows = state[3] if state.shape[0] > 3 else 0
    for x in b:
        if x == 10:
            if line >= skip and commas != want and length > 1:
                return True
            if line >= skip and length > 1:
                rows += 1
            line += 1
            commas = 0
            length = 0
        else:
            length += 1
            if x == 44:
                commas += 1
    state[0], state[1], state[2] = line, commas, length
    if state.shape[0] > 3:
        state[3] = rows
    return False


def _data_lines(path, nfield, skip):
    """One compiled pass over the bytes (:func:`_field_counts_differ`'s): whether a line after the first ``skip``
    has other than ``nfield`` − 1 commas, and the number of lines after them that are not blank (the rows numpy's
    reader returns, where none differs)."""
    state = np.zeros(4, dtype=np.int64)
    with open(path, "rb") as f:
        while blk := f.read(1 << 24):
            if _count_block(np.frombuffer(blk, dtype=np.uint8), nfield - 1, skip, state):
                return True, -1
    last = state[0] >= skip and state[2] > 1
    return bool(last and state[1] != nfield - 1), int(state[3] + last)


def _field_counts_differ(path, nfield, skip):
    """Whether a line after the first ``skip`` (the comments and the header) has other than ``nfield`` − 1 commas.

    numpy's reader takes the columns it is asked for and ignores a row's extra fields: a decimal comma ("1,5") was
    read as 1, silently. This counts commas per line, compiled, over 16 MB blocks (about 1 ns a byte); a quoted
    comma or a line of blanks counts too, so a True sends the file to the exact, slow scan
    (:func:`_locate_bad_field`), which decides.
    """
    state = np.zeros(3, dtype=np.int64)
    with open(path, "rb") as f:
        while blk := f.read(1 << 24):
            if _count_block(np.frombuffer(blk, dtype=np.uint8), nfield - 1, skip, state):
                return True
    # the last line, without a newline
    return bool(state[0] >= skip and state[2] > 1 and state[1] != nfield - 1)


def _locate_bad_field(path, header, cols, name):
    """Slow scan (error path only): the first row, column and text that is not a number."""
    with _open_text(path, name) as fh:
        reader = _csv_rows(fh, name)
        next(reader)
        for i, row in enumerate(reader, start=2):
            if not row or not any(x.strip() for x in row):
                continue
            if len(row) != len(header):
                return f"{name}: row {i}: {len(row)} fields, the header has {len(header)}"
            for c in cols:
                v = row[header.index(c)].strip()
                if not v:
                    continue
                try:
                    float(v)
                except ValueError:
                    return f"{name}: row {i}, column {c}: not a number: {_shown(v)}; expected a decimal number"
    return None


def read_table_csv(path, required, optional=(), carry=False, name=None, columns=None):
    """Read the numeric columns of a CSV with numpy's C parser.

    Parameters
    ----------
    path : str or path-like
    required : sequence of str
        Columns that must be present (read as float64).
    optional : sequence of str
        Numeric columns read when present.
    carry : bool
        Also return every other column as text (for writing back).
    name : str, optional
        Name used in messages (default: the path).

    Returns
    -------
    header : list of str
        Column names in file order.
    data : dict of str → ndarray, shape (N,)
        float64; empty fields are NaN.
    extra : dict of str → ndarray of str, shape (N,)
        Carried columns (empty unless ``carry``).

    Raises
    ------
    ValueError
        Missing or duplicate columns, a field that is not a number (file, 1-based row counting the
        header as row 1, column), rows with the wrong number of fields, no data rows.
    """
    name = str(path) if name is None else name
    inv = {v: k for k, v in (columns or {}).items()}
    with _open_text(path, name) as fh:
        preamble = fh.preamble
        try:
            header = _parse_header(fh.readline(), name)
            if inv:
                absent = [v for v in inv if v not in header]
                if absent:
                    raise ValueError(f"{name}: --columns names {', '.join(absent)}, not in the header "
                                     f"({', '.join(header)})")
                header = [inv.get(h, h) for h in header]
        except UnicodeDecodeError as e:
            raise ValueError(f"{name}: not UTF-8 text (byte 0x{e.object[e.start]:02x}); save it as UTF-8") from None
        missing = [c for c in required if c not in header]
        if missing:
            raise ValueError(f"{name}: missing column(s) {', '.join(missing)}; found {', '.join(header)}")
        cols = list(required) + [c for c in optional if c in header]
        use = [header.index(c) for c in cols]
        start = fh.tell()
        a = _read_blocks(path, fh, use, len(header), len(preamble) + 1)
        if a is not None:
            data = {c: a[i] for i, c in enumerate(cols)}
            return header, data, _carried(path, name, header, cols) if carry else {}
        fh.seek(start)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "input contained no data" is raised below
                a = np.loadtxt(fh, delimiter=",", usecols=use, ndmin=2, comments=None, dtype=float)
        except UnicodeDecodeError as e:
            raise ValueError(f"{name}: not UTF-8 text (byte 0x{e.object[e.start]:02x}); save it as UTF-8") from None
        except ValueError as e:
            if "''" in str(e):
                a = None  # empty fields: read again, empty → NaN (slow path; the caller decides about NaN)
            else:
                raise ValueError(_locate_bad_field(path, header, cols, name) or f"{name}: {e}") from None
    if a is None:
        with _open_text(path, name) as fh:
            fh.readline()
            conv = {j: (lambda x: float(x) if x.strip() else np.nan) for j in use}
            try:
                a = np.loadtxt(fh, delimiter=",", usecols=use, ndmin=2, comments=None, dtype=float, converters=conv)
            except ValueError as e:
                raise ValueError(_locate_bad_field(path, header, cols, name) or f"{name}: {e}") from None
    if a.shape[0] == 0:
        raise ValueError(f"{name}: no data rows")
    if _field_counts_differ(path, len(header), len(preamble) + 1):
        bad = _locate_bad_field(path, header, cols, name)
        if bad:
            raise ValueError(bad)
    data = {c: np.ascontiguousarray(a[:, i]) for i, c in enumerate(cols)}
    return header, data, _carried(path, name, header, cols) if carry else {}


def _carried(path, name, header, cols):
    """The columns other than ``cols``, as text (N,) each."""
    extra = {}
    other = [i for i, h in enumerate(header) if h not in cols]
    if other:
        with _open_text(path, name) as fh:
            rows = [r for r in _csv_rows(fh, name) if r and any(x.strip() for x in r)][1:]
        for i in other:
            extra[header[i]] = np.asarray([r[i] for r in rows], dtype=object)
    return extra


_BLOCK_CHARS = 1 << 22
"""Characters :func:`_read_blocks` parses at a time (4 MB)."""


def _read_blocks(path, fh, use, nfield, skip):
    """The numeric columns ``use`` of a clean file, a block at a time into their final arrays, or None.

    numpy's reader on the whole file held its growing (N, k) array and then a copy per column: 2.5 times the
    record (a day at 100 Hz, 1.3 GB of text, peaked at 1.8 GB). Here one compiled pass counts the rows (and checks
    every line's fields, as :func:`_field_counts_differ`), the columns are allocated once and each 4 MB of text is
    parsed by numpy's reader into them. A file with anything else — a line of other field count, an empty or
    non-numeric field, a blank line of spaces — returns None: the whole-file path reads it and names its errors.
    ``fh`` is positioned after the header; it is left anywhere (the caller seeks back).
    """
    differs, n = _data_lines(path, nfield, skip)
    if differs or n <= 0:
        return None
    out = [np.empty(n) for _ in use]
    r, rest = 0, ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a block of blank lines: "input contained no data"
        while True:
            try:
                txt = fh.read(_BLOCK_CHARS)
            except UnicodeDecodeError:
                return None
            if txt:
                txt = rest + txt
                cut = txt.rfind("\n") + 1
                txt, rest = txt[:cut], txt[cut:]
            else:
                txt, rest = rest, ""
            if not txt:
                break
            try:
                b = np.loadtxt(io.StringIO(txt), delimiter=",", usecols=use, ndmin=2, comments=None, dtype=float)
            except ValueError:
                return None
            if r + b.shape[0] > n:
                return None
            for j in range(len(use)):
                out[j][r:r + b.shape[0]] = b[:, j]
            r += b.shape[0]
    return out if r == n else None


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
