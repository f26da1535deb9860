"""Reading CSV files: the text checks, numpy's C parser (a clean file a block at a time) and the error scans.

Split out of :mod:`insthermal.fileio`, which re-exports :func:`read_table_csv` and the helpers it used to hold.
"""

from __future__ import annotations

import csv
import io
import warnings

import numpy as np
from numba import njit

__all__ = ["read_table_csv"]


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
    """Commas per line over the bytes ``b``; ``state`` = [line, commas and length of the line so far, the
    non-blank lines after the first ``skip``] carried between blocks. True at the first line after the first
    ``skip`` with other than ``want`` commas (a blank line has none and passes)."""
    line, commas, length, rows = state[0], state[1], state[2], state[3]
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
    state[0], state[1], state[2], state[3] = line, commas, length, rows
    return False


def _data_lines(path, nfield, skip):
    """Whether a line after the first ``skip`` (the comments and the header) has other than ``nfield`` − 1 commas,
    and the number of lines after them that are not blank (the rows numpy's reader returns, where none differs).

    numpy's reader takes the columns it is asked for and ignores a row's extra fields: a decimal comma ("1,5") was
    read as 1, silently. This counts commas per line, compiled, over 16 MB blocks (about 1 ns a byte); a quoted
    comma or a line of blanks counts too, so a True sends the file to the exact, slow scan
    (:func:`_locate_bad_field`), which decides. Returns (differs, rows), rows −1 where a line differs.
    """
    state = np.zeros(4, dtype=np.int64)
    with open(path, "rb") as f:
        while blk := f.read(1 << 24):
            if _count_block(np.frombuffer(blk, dtype=np.uint8), nfield - 1, skip, state):
                return True, -1
    # the last line, without a newline
    last = state[0] >= skip and state[2] > 1
    return bool(last and state[1] != nfield - 1), int(state[3] + last)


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
        # one compiled pass: the field counts the whole-file path checks, the rows the block reader allocates
        differs, n = _data_lines(path, len(header), len(preamble) + 1)
        start = fh.tell()
        a = None if differs or n <= 0 else _read_blocks(fh, use, n)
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
    if differs:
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


def _read_blocks(fh, use, n):
    """The numeric columns ``use`` of a clean file of ``n`` rows (:func:`_data_lines`: no line of another field
    count), a block at a time into their final arrays, or None.

    numpy's reader on the whole file held its growing (N, k) array and then a copy per column: 2.5 times the
    record (a day at 100 Hz, 1.3 GB of text, peaked at 1.8 GB). Here the columns are allocated once and each 4 MB
    of text is parsed by numpy's reader into them. A file with anything else — an empty or non-numeric field, a
    row count other than ``n`` — returns None: the whole-file path reads it and names its errors. ``fh`` is
    positioned after the header; it is left anywhere (the caller seeks back).
    """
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
