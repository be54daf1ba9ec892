"""Compiled scanners for the text formats (OBJ, OFF, ASCII PLY).

The readers cut the lines they want out of the file as one ``uint8`` array and hand
it to these kernels, which find the tokens (whitespace as :meth:`bytes.split`: space,
``\\t \\n \\v \\f \\r``), count them per line, and parse integers.  Floats are never
parsed here: :func:`floats_at` copies the tokens into a fixed-width byte matrix and
lets numpy's string-to-float cast (correctly rounded, like Python's ``float``)
convert them all at once.

Every kernel checks its indices against the array sizes, so malformed or hostile
input cannot make it read or write out of bounds.  All kernels live in this one
module because numba's cache does not notice edits in other files.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ._common import to_numbers

__all__ = [
    "count_line_tokens",
    "token_spans",
    "copy_lines",
    "first_tokens",
    "parse_face_tokens",
    "walk_tokens",
    "ints_at",
    "spans",
    "floats_at",
    "FACE_ERRORS",
]

#: Messages for the error codes of :func:`parse_face_tokens`.
FACE_ERRORS = {
    1: "the vertex index is not a whole number",
    2: "the texture index is not a whole number",
    3: "the normal index is not a whole number",
    4: "more than two '/'",
    5: "unexpected characters after the index",
    6: "an index has more than 18 digits",
}

_LONG = 64  # longer number tokens (never seen in practice) are converted one by one


@kernel
def _is_space(ch):
    return ch == 32 or (ch >= 9 and ch <= 13)


@kernel
def next_token(b, i, line):
    """The token at or after ``b[i]``: (start, end, line), ``line`` counting the newlines
    skipped on the way; ``start == b.size`` when there is none."""
    n = b.size
    while i < n:
        ch = b[i]
        if ch == 10:
            line += 1
        elif not _is_space(ch):
            break
        i += 1
    j = i
    while j < n and not _is_space(b[j]):
        j += 1
    return i, j, line


@kernel
def count_line_tokens(b, counts):
    """Add the number of tokens on each newline-separated line of ``b`` to ``counts``."""
    i, line = 0, 0
    while True:
        s, i, line = next_token(b, i, line)
        if s >= b.size:
            break
        if line < counts.size:
            counts[line] += 1


@kernel
def token_spans(b, start, length, line):
    """Start, length and line number (0-based) of the first ``start.size`` tokens of ``b``."""
    i, ln, t = 0, 0, 0
    while t < start.size:
        s, i, ln = next_token(b, i, ln)
        if s >= b.size:
            break
        start[t] = s
        length[t] = i - s
        line[t] = ln
        t += 1


@kernel
def copy_lines(src, s, e, offsets, out):
    """Copy ``src[s[i]:e[i]]`` and a newline to ``out[offsets[i]:offsets[i + 1]]`` for each line ``i``."""
    for i in range(s.size):
        o = offsets[i]
        if s[i] < 0 or e[i] > src.size or e[i] < s[i] or o + (e[i] - s[i]) + 1 > out.size:
            continue  # the caller sizes ``out`` from the same ``s`` and ``e``: never taken
        for j in range(s[i], e[i]):
            out[o] = src[j]
            o += 1
        if o < out.size:
            out[o] = 10


@kernel
def first_tokens(b, take, start, length):
    """Start and length of the first ``take`` tokens of each line (length 0 where a line has fewer)."""
    i, line, k = 0, 0, 0
    while True:
        s, i, ln = next_token(b, i, line)
        if s >= b.size:
            break
        if ln != line:
            line, k = ln, 0
        r = line * take + k
        if k < take and r < start.size:
            start[r] = s
            length[r] = i - s
        k += 1


@kernel
def _pack_tokens(b, start, length, chars):
    """Copy each token into a row of the fixed-width byte matrix ``chars`` (numpy ``S`` layout)."""
    width = chars.shape[1]
    for r in range(start.size):
        for j in range(min(length[r], width)):
            if start[r] + j < b.size:
                chars[r, j] = b[start[r] + j]


@kernel
def _scan_int(b, i, end):
    """Read ``[+-]digits`` at ``b[i]`` (up to ``end``): (value, next position, error code or 0)."""
    sign = 1
    if i < end and (b[i] == 45 or b[i] == 43):
        if b[i] == 45:
            sign = -1
        i += 1
    value = np.int64(0)
    digits = 0
    while i < end and b[i] >= 48 and b[i] <= 57:
        if digits == 18:
            return 0, i, 6
        value = value * 10 + (np.int64(b[i]) - 48)
        digits += 1
        i += 1
    if digits == 0:
        return 0, i, 1
    return sign * value, i, 0


@kernel
def parse_face_tokens(b, v, vt, has_vt, error):
    """Parse every ``v``, ``v/vt``, ``v/vt/vn``, ``v//vn`` token of an OBJ face block ``b``.

    ``v``, ``vt`` and ``has_vt`` have one slot per token (counted by
    :func:`count_line_tokens`); ``vn`` is checked but not kept.  On a bad token,
    ``error`` gets (code, byte position of the token, its corner index; codes in
    :data:`FACE_ERRORS`) and the scan stops.
    """
    n = b.size
    i = 0
    c = 0
    while i < n:
        ch = b[i]
        if _is_space(ch):
            i += 1
            continue
        if c >= v.size:  # cannot happen when the counts come from the same block
            error[0] = 5
            error[1] = i
            error[2] = v.size - 1
            return
        start = i
        code = 0
        value, i, err = _scan_int(b, i, n)
        if err:
            code = 6 if err == 6 else 1
        v[c] = value
        vt[c] = 0
        has_vt[c] = False
        if code == 0 and i < n and b[i] == 47:  # '/'
            i += 1
            if i < n and b[i] != 47 and not _is_space(b[i]):
                value, i, err = _scan_int(b, i, n)
                if err:
                    code = 6 if err == 6 else 2
                vt[c] = value
                has_vt[c] = True
            if code == 0 and i < n and b[i] == 47:
                i += 1
                if i < n and not _is_space(b[i]):
                    value, i, err = _scan_int(b, i, n)
                    if err:
                        code = 6 if err == 6 else 3
            if code == 0 and i < n and b[i] == 47:
                code = 4
        if code == 0 and i < n and not _is_space(b[i]):
            code = 5
        if code:
            error[0] = code
            error[1] = start
            error[2] = c
            return
        c += 1


@kernel
def walk_tokens(b, start, length, t0, is_list, starts, counts, out):
    """Walk ``starts.shape[1]`` records of an ASCII PLY element over the token spans.

    ``starts[j, r]`` gets the token of property ``j`` in record ``r`` (a list's count
    token), ``counts[l, r]`` the length of list ``l``.  ``out`` gets (next token,
    error, record, token): error 1 means the tokens ran out, 2 a count that is not a
    whole number, 3 a negative count.
    """
    total = start.size
    t = t0
    for r in range(starts.shape[1]):
        li = 0
        for j in range(is_list.size):
            if t >= total:
                out[1], out[2], out[3] = 1, r, t
                return
            starts[j, r] = t
            if is_list[j]:
                s = start[t]
                value, end, err = _scan_int(b, s, s + length[t])
                if err or end != s + length[t]:
                    out[1], out[2], out[3] = 2, r, t
                    return
                if value < 0:
                    out[1], out[2], out[3] = 3, r, t
                    return
                if value > total:
                    out[1], out[2], out[3] = 1, r, total
                    return
                counts[li, r] = value
                li += 1
                t += 1 + value
            else:
                t += 1
    if t > total:
        out[1], out[2], out[3] = 1, starts.shape[1] - 1, total
        return
    out[0] = t


@kernel
def ints_at(b, start, length, out):
    """Parse each token ``b[start:start + length]`` as ``[+-]digits``; return the first bad one, or -1."""
    for r in range(start.size):
        s = start[r]
        e = min(s + length[r], b.size)
        value, end, err = _scan_int(b, s, e)
        if err or end != e or length[r] == 0:
            return r
        out[r] = value
    return -1


def spans(b: np.ndarray, n_lines: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every token of ``b``: (start, length, 0-based line), each (T,) int64."""
    lines = int(np.count_nonzero(b == 10)) + 1 if n_lines is None else n_lines
    per_line = np.zeros(lines, dtype=np.int64)
    count_line_tokens(b, per_line)
    total = int(per_line.sum())
    start = np.zeros(total, dtype=np.int64)
    length = np.zeros(total, dtype=np.int64)
    line = np.zeros(total, dtype=np.int64)
    token_spans(b, start, length, line)
    return start, length, line


def floats_at(b: np.ndarray, start: np.ndarray, length: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The tokens ``b[start:start + length]`` as float64; tokens of length 0 read as 0.

    Returns
    -------
    values : (n,) float64, or None when a token is not a number
    bad : int
        The index of the first token that is not a number (-1 when all are).
    """
    n = start.size
    long = np.flatnonzero(length > _LONG)
    width = int(min(length.max(initial=1), _LONG)) or 1
    chars = np.zeros((n, width), dtype=np.uint8)
    _pack_tokens(b, start, np.where(length > _LONG, 0, length), chars)
    chars[length == 0, 0] = ord("0")  # missing values, and the long ones for now
    chars[long, 0] = ord("0")
    values, bad = to_numbers(chars.view(f"S{width}").ravel(), np.float64)
    if values is None:
        return None, bad
    for j in long.tolist():
        one, _ = to_numbers(np.array([b[start[j] : start[j] + length[j]].tobytes()]), np.float64)
        if one is None:
            return None, j
        values[j] = one[0]
    return values, -1
