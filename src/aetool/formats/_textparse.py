"""Compiled parser for numeric delimited text: the fast path of :mod:`aetool.formats.text`.

Why our own parser: ``pandas.read_csv`` is fast on a whole file, but streamed with
``chunksize`` (which a multi-gigabyte recording needs) it is about 1.7x slower in pandas 3, and
that is the only way pandas streams. This kernel tokenizes and converts in one pass over a byte
buffer, writing each wanted column straight into a float64 block.

It handles what bench exports contain: one-byte delimiters or runs of blanks, ``.`` or ``,`` as
decimal mark, ``\\n`` or ``\\r\\n`` line ends, blanks around numbers, empty fields and blank lines
(NaN), ``nan``/``NaN`` and ``inf``/``Infinity`` (either sign, any case for inf). Anything else (a
quote, a word, ``NA``) stops the kernel at that line and the caller hands those lines to pandas,
so the result is what ``pandas.read_csv`` gives, only faster on plain numbers.

Conversion is correctly rounded (equal to Python's ``float()``): Clinger's exact fast path when
the decimal significand fits 53 bits and the power of ten is exact, else the Eisel-Lemire
algorithm (Lemire, "Number parsing at a gigabyte per second", Software: Practice and Experience
51(8), 2021) with a 128-bit table of powers of five. The rare inputs neither can decide
(more than 19 significant digits, subnormal results, an ambiguous product) are listed for the
caller to convert with ``float()``.
"""

from __future__ import annotations

import math

import numpy as np

from aetool._numba import jit

#: kernel status: the range was parsed (or the row capacity was reached)
DONE = 0
#: a field the kernel does not parse starts the line at the returned position
FOREIGN = 1
#: the line at the returned position has more fields than the file's first row
TOO_MANY = 2
#: the list of fields left to ``float()`` is full: convert them and call again
SLOW_FULL = 3

#: decimal exponents covered by the power-of-five table (fast_float's range for binary64)
Q_MIN, Q_MAX = -342, 308


def _powers_of_five() -> tuple[np.ndarray, np.ndarray]:
    """High and low 64-bit words of 5**q normalised to 128 bits, q in [Q_MIN, Q_MAX].

    Negative powers are the reciprocal rounded up, as the Eisel-Lemire bound assumes; exact
    Python integers make the table independent of any floating-point arithmetic.
    """
    hi = np.empty(Q_MAX - Q_MIN + 1, dtype=np.uint64)
    lo = np.empty_like(hi)
    for i, q in enumerate(range(Q_MIN, Q_MAX + 1)):
        if q < 0:
            p5 = 5**-q
            z = p5.bit_length()
            b = z + 127 if q >= -27 else 2 * z + 128
            c = (1 << b) // p5 + 1
            while c >= 1 << 128:
                c >>= 1
        else:
            c = 5**q
            while c < 1 << 127:
                c <<= 1
            while c >= 1 << 128:
                c >>= 1
        hi[i] = c >> 64
        lo[i] = c & 0xFFFFFFFFFFFFFFFF
    return hi, lo


P5_HI, P5_LO = _powers_of_five()
#: powers of ten that float64 holds exactly (Clinger's fast path)
P10 = np.array([10.0**k for k in range(23)])

_M32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_ONE = np.uint64(1)
_ALL = np.uint64(0xFFFFFFFFFFFFFFFF)
_TWO53 = np.uint64(1 << 53)
_HIDDEN = np.uint64(1 << 52)
_MASK9 = np.uint64(0x1FF)
_TEN = np.uint64(10)

NL, CR, SPACE, TAB, QUOTE = 10, 13, 32, 9, 34
PLUS, MINUS, DOT, ZERO, NINE = 43, 45, 46, 48, 57
#: delimiter value meaning "runs of blanks"
WHITESPACE = -1


@jit(inline="always")
def _mul128(a, b):  # pragma: no cover - compiled
    """(high, low) 64-bit words of the 128-bit product of two uint64."""
    a0 = a & _M32
    a1 = a >> _S32
    b0 = b & _M32
    b1 = b >> _S32
    p00 = a0 * b0
    p01 = a0 * b1
    p10 = a1 * b0
    mid = (p00 >> _S32) + (p01 & _M32) + (p10 & _M32)
    lo = (p00 & _M32) | (mid << _S32)
    hi = a1 * b1 + (p01 >> _S32) + (p10 >> _S32) + (mid >> _S32)
    return hi, lo


@jit(inline="always")
def _leading_zeros(w):  # pragma: no cover - compiled
    n = 0
    for bits in (32, 16, 8, 4, 2, 1):
        if w >> np.uint64(64 - bits) == 0:
            w = w << np.uint64(bits)
            n += bits
    return n, w


@jit
def decimal_to_float(w, q):  # pragma: no cover - compiled
    """``w * 10**q`` rounded to the nearest float64 (ties to even): (True, value), or
    (False, 0.0) when undecided. ``w`` is a non-zero uint64 significand, ``q`` the decimal
    exponent."""
    if w <= _TWO53 and -22 <= q <= 22:
        # Clinger: both operands exact, so one IEEE operation rounds correctly
        return True, (np.float64(w) * P10[q] if q >= 0 else np.float64(w) / P10[-q])
    if q < Q_MIN:
        return False, 0.0  # zero or a subnormal: float() decides
    if q > Q_MAX:
        return True, np.inf
    lz, w = _leading_zeros(w)
    i = q - Q_MIN
    hi, lo = _mul128(w, P5_HI[i])
    if hi & _MASK9 == _MASK9:
        hi2, _ = _mul128(w, P5_LO[i])
        lo = lo + hi2
        if hi2 > lo:
            hi += _ONE
        if lo == _ALL and (q < -27 or q > 55):
            return False, 0.0
    upper = hi >> np.uint64(63)
    shift = upper + np.uint64(9)
    mant = hi >> shift
    power2 = (((152170 + 65536) * q) >> 16) + 63 + np.int64(upper) - lz + 1023
    if power2 <= 0:
        return False, 0.0  # subnormal
    if lo <= _ONE and -4 <= q <= 23 and mant & np.uint64(3) == _ONE:
        if mant << shift == hi:
            mant &= ~_ONE  # exactly halfway: round to even
    mant += mant & _ONE
    mant >>= _ONE
    if mant >= _TWO53:
        mant = _HIDDEN
        power2 += 1
    if power2 >= 0x7FF:
        return True, np.inf
    # mant holds 53 bits (hidden bit included): exact in float64, and ldexp is exact here
    return True, math.ldexp(np.float64(mant), int(power2) - 1075)


@jit(inline="always")
def _ends_field(c, sep):  # pragma: no cover - compiled
    if sep == WHITESPACE:
        return c == SPACE or c == TAB or c == NL or c == CR
    return c == sep or c == NL or c == CR


@jit(inline="always")
def _word(buf, p, end, word, any_case):  # pragma: no cover - compiled
    """Position after ``word`` (bytes) at ``p``, or -1."""
    n = len(word)
    if p + n > end:
        return -1
    for k in range(n):
        c = buf[p + k]
        if any_case and 65 <= c <= 90:
            c += 32
        if c != word[k]:
            return -1
    return p + n


_NAN_WORD = np.frombuffer(b"nan", dtype=np.uint8)
_NAN_WORD_MIXED = np.frombuffer(b"NaN", dtype=np.uint8)
_INF_WORD = np.frombuffer(b"inf", dtype=np.uint8)
_INFINITY_WORD = np.frombuffer(b"infinity", dtype=np.uint8)

# what _general_field found
_OK, _SLOW, _FOREIGN_FIELD = 0, 1, 2


@jit(inline="always")
def _skip_blanks(buf, p, end, sep):  # pragma: no cover - compiled
    """Position after the blanks at ``p`` (a tab is no blank when it is the delimiter)."""
    while p < end and (buf[p] == SPACE or (buf[p] == TAB and sep != TAB)):
        p += 1
    return p


@jit
def _special(buf, p, end, sep, neg, plus):  # pragma: no cover - compiled
    """A field without digits at ``p`` (after its sign): nan or inf, else unknown.

    Returns (known, position at the field's end, value).
    """
    value = np.nan
    q = _word(buf, p, end, _INF_WORD, True)
    if q >= 0:
        r = _word(buf, p, end, _INFINITY_WORD, True)
        q = r if r >= 0 else q
        value = -np.inf if neg else np.inf
    elif not plus:  # pandas reads "nan", "NaN", "-nan", "-NaN", not "+nan"
        q = _word(buf, p, end, _NAN_WORD, False)
        if q < 0:
            q = _word(buf, p, end, _NAN_WORD_MIXED, False)
    if q < 0:
        return False, p, value
    if sep != WHITESPACE:
        q = _skip_blanks(buf, q, end, sep)
    return q >= end or _ends_field(buf[q], sep), q, value


@jit
def _general_field(buf, p, end, sep, dec, wanted):  # pragma: no cover - compiled
    """Every field the fast path of :func:`parse_rows` does not take: blanks around the
    number, an empty field, ``+``, leading zeros past 19 digits, nan/inf, a column not wanted.

    Returns (kind, position at the field's end, value): kind :data:`_OK`, :data:`_SLOW` (a
    number for ``float()``) or :data:`_FOREIGN_FIELD`.
    """
    ws = sep == WHITESPACE
    if not wanted:
        while p < end and not _ends_field(buf[p], sep):
            if buf[p] == QUOTE:
                return _FOREIGN_FIELD, p, np.nan
            p += 1
        return _OK, p, np.nan
    if not ws:
        p = _skip_blanks(buf, p, end, sep)
    if p >= end or _ends_field(buf[p], sep):
        return _OK, p, np.nan  # an empty field
    neg = buf[p] == MINUS
    plus = buf[p] == PLUS
    if neg or plus:
        p += 1
    # leading zeros carry no significant digit: skipping them keeps 19 digits for the rest
    zeros = p
    while p < end and buf[p] == ZERO:
        p += 1
    seen = p > zeros
    mant = np.uint64(0)
    n_digits = 0
    exp10 = 0
    while p < end and ZERO <= buf[p] <= NINE:
        mant = mant * _TEN + np.uint64(int(buf[p]) - ZERO)
        n_digits += 1
        p += 1
    if p < end and buf[p] == dec:
        p += 1
        if n_digits == 0:
            zeros = p
            while p < end and buf[p] == ZERO:
                p += 1
            exp10 = zeros - p
            seen = seen or p > zeros
        frac = p
        while p < end and ZERO <= buf[p] <= NINE:
            mant = mant * _TEN + np.uint64(int(buf[p]) - ZERO)
            p += 1
        n_digits += p - frac
        exp10 -= p - frac
    if n_digits == 0 and not seen:
        known, p, value = _special(buf, p, end, sep, neg, plus)
        return (_OK if known else _FOREIGN_FIELD), p, value
    if p < end and (buf[p] == 101 or buf[p] == 69):  # e E
        p += 1
        eneg = False
        if p < end and (buf[p] == MINUS or buf[p] == PLUS):
            eneg = buf[p] == MINUS
            p += 1
        if p >= end or buf[p] < ZERO or buf[p] > NINE:
            return _FOREIGN_FIELD, p, np.nan
        e = 0
        while p < end and ZERO <= buf[p] <= NINE:
            if e < 100000:  # saturate: the value is 0 or inf long before
                e = e * 10 + (int(buf[p]) - ZERO)
            p += 1
        exp10 += -e if eneg else e
    if not ws:
        p = _skip_blanks(buf, p, end, sep)
    if p < end and not _ends_field(buf[p], sep):
        return _FOREIGN_FIELD, p, np.nan
    if n_digits > 19:
        return _SLOW, p, np.nan
    if mant == 0:
        return _OK, p, -0.0 if neg else 0.0
    ok, value = decimal_to_float(mant, exp10)
    if not ok:
        return _SLOW, p, np.nan
    return _OK, p, -value if neg else value


@jit
def parse_rows(
    buf, pos, end, sep, dec, colmap, out, row, cap, slow, nslow
):  # pragma: no cover - compiled
    """Parse whole lines of ``buf[pos:end]``: see :func:`_parse_rows`.

    ``buf`` must be writable and hold at least one byte past ``end``: the kernel puts a
    sentinel there for the time of the call (a byte that ends every number), so the digit
    loops need no bounds test (7 % faster measured), and restores it.
    """
    saved = buf[end]
    buf[end] = 0
    result = _parse_rows(buf, pos, end, sep, dec, colmap, out, row, cap, slow, nslow)
    buf[end] = saved
    return result


@jit
def _parse_rows(
    buf, pos, end, sep, dec, colmap, out, row, cap, slow, nslow
):  # pragma: no cover - compiled
    """Parse whole lines of ``buf[pos:end]`` into the float64 block ``out`` (one row per
    wanted column), from block column ``row`` on, until ``end`` or ``cap`` rows.

    ``colmap[k]`` is the block row of file column ``k``, or -1 for a column not wanted; ``sep``
    is the delimiter byte or :data:`WHITESPACE`; ``dec`` the decimal mark. A missing trailing
    field (or a blank line) is NaN, as pandas reads it. Fields for ``float()`` are appended to
    ``slow`` as (byte start, byte stop, block row, block column), NaN in ``out`` until then.

    Returns (status, position, row, nslow): :data:`DONE`, or the status and the start of the
    line that stopped the kernel (rows before it are complete).

    Each field first meets a fast path written out in this loop: ``[-]digits[.digits][e±dd]``
    right before the delimiter, at most 19 significant digits. Anything else goes to
    :func:`_general_field`. Numba passes a helper's tuple of results through memory, so the
    common case is kept free of calls (measured about 20 % faster than one general path).
    """
    n_cols = len(colmap)
    ws = sep == WHITESPACE
    while pos < end and row < cap:
        line = pos
        if ws:
            pos = _skip_blanks(buf, pos, end, sep)
        col = 0
        if pos < end and buf[pos] != NL and buf[pos] != CR:
            while True:
                if col >= n_cols:
                    return TOO_MANY, line, row, nslow
                dst = colmap[col]
                start = pos
                if dst < 0 and not ws:
                    # a column not wanted: on to its end (a quote: pandas decides)
                    while pos < end:
                        c = buf[pos]
                        if c == sep or c == NL or c == CR:
                            break
                        if c == QUOTE:
                            return FOREIGN, line, row, nslow
                        pos += 1
                else:
                    # ---- fast path
                    neg = buf[pos] == MINUS
                    if neg:
                        pos += 1
                    mant = np.uint64(0)
                    n_int = 0
                    while True:  # the sentinel at buf[end] stops every digit loop
                        d = buf[pos]
                        if d < ZERO or d > NINE:
                            break
                        mant = mant * _TEN + np.uint64(int(d) - ZERO)
                        n_int += 1
                        pos += 1
                    # "0.00123": the zeros are not significant (past 19 digits mant wraps, maybe
                    # to 0: then it is no zero)
                    n_sig = n_int if mant != 0 or n_int > 19 else 0
                    exp10 = 0
                    n_frac = 0
                    if pos < end and buf[pos] == dec:
                        pos += 1
                        frac = pos
                        while True:
                            d = buf[pos]
                            if d < ZERO or d > NINE:
                                break
                            mant = mant * _TEN + np.uint64(int(d) - ZERO)
                            pos += 1
                        n_frac = pos - frac
                        n_sig += n_frac
                        exp10 = -n_frac
                    fast = n_int + n_frac > 0 and n_sig <= 19 and dst >= 0
                    if fast and pos < end and (buf[pos] == 101 or buf[pos] == 69):  # e E
                        pos += 1
                        eneg = False
                        if pos < end and (buf[pos] == MINUS or buf[pos] == PLUS):
                            eneg = buf[pos] == MINUS
                            pos += 1
                        e = 0
                        n_exp = 0
                        while ZERO <= buf[pos] <= NINE:
                            if e < 100000:  # saturate: the value is 0 or inf long before
                                e = e * 10 + (int(buf[pos]) - ZERO)
                            n_exp += 1
                            pos += 1
                        fast = n_exp > 0
                        exp10 += -e if eneg else e
                    if fast and pos < end:
                        t = buf[pos]
                        fast = t == sep or t == NL or t == CR or (ws and (t == SPACE or t == TAB))
                    kind = _OK
                    if fast:
                        if mant == 0:
                            value = 0.0
                        elif mant <= _TWO53 and -22 <= exp10 <= 22:
                            # Clinger: both operands exact, one IEEE operation rounds correctly
                            value = np.float64(mant)
                            value = value * P10[exp10] if exp10 >= 0 else value / P10[-exp10]
                        else:
                            ok, value = decimal_to_float(mant, exp10)
                            if not ok:
                                kind = _SLOW
                        if neg:
                            value = -value
                    else:
                        # ---- everything else
                        kind, pos, value = _general_field(buf, start, end, sep, dec, dst >= 0)
                        if kind == _FOREIGN_FIELD:
                            return FOREIGN, line, row, nslow
                    if kind == _SLOW:
                        if nslow == slow.shape[0]:
                            return SLOW_FULL, line, row, nslow
                        slow[nslow, 0] = start
                        slow[nslow, 1] = pos
                        slow[nslow, 2] = dst
                        slow[nslow, 3] = row
                        nslow += 1
                        value = np.nan
                    if dst >= 0:
                        out[dst, row] = value
                col += 1
                # ---- the field's end: delimiter, or the line's end
                if pos >= end or buf[pos] == NL or buf[pos] == CR:
                    break
                if ws:
                    pos = _skip_blanks(buf, pos, end, sep)
                    if pos >= end or buf[pos] == NL or buf[pos] == CR:
                        break
                    continue
                pos += 1  # the delimiter
                if pos >= end or buf[pos] == NL or buf[pos] == CR:
                    # a delimiter ends the line: one more, empty field
                    if col >= n_cols:
                        return TOO_MANY, line, row, nslow
                    if colmap[col] >= 0:
                        out[colmap[col], row] = np.nan
                    col += 1
                    break
        elif ws and pos > line:
            return FOREIGN, line, row, nslow  # a line of blanks: pandas decides
        # fields missing at the end of the line (and blank lines) read as NaN
        while col < n_cols:
            dst = colmap[col]
            if dst >= 0:
                out[dst, row] = np.nan
            col += 1
        if pos < end and buf[pos] == CR:
            pos += 1
            if pos < end and buf[pos] != NL:
                return FOREIGN, line, row, nslow  # a bare CR: pandas decides
        if pos < end:
            pos += 1  # the newline
        row += 1
    return DONE, pos, row, nslow


_LANES_1 = np.uint64(0x0101010101010101)
_LANES_NL = np.uint64(0x0A0A0A0A0A0A0A0A)
_LANES_LOW7 = np.uint64(0x7F7F7F7F7F7F7F7F)


@jit
def count_newlines(buf, n):  # pragma: no cover - compiled
    """Number of ``\\n`` bytes in ``buf[:n]``.

    Eight bytes at a time (a byte-by-byte loop runs at ≈ 4 GB/s here, this at ≈ 9 GB/s; the
    header of a text file counts its rows this way before the parse): in ``v = word ^ "\\n"*8``
    a newline is a zero byte, and ``((v & 0x7f..) + 0x7f..) | v`` has a byte's high bit clear
    exactly where that byte is zero (no carry crosses bytes). The per-byte flags add up in eight
    one-byte lanes, emptied every 255 words before a lane could overflow.
    """
    words = n // 8
    w = buf[: words * 8].view(np.uint64)
    total = 0
    i = 0
    while i < words:
        stop = min(words, i + 255)
        lanes = np.uint64(0)
        for j in range(i, stop):
            v = w[j] ^ _LANES_NL
            lanes += (~(((v & _LANES_LOW7) + _LANES_LOW7) | v) >> np.uint64(7)) & _LANES_1
        for k in range(8):
            total += int((lanes >> np.uint64(8 * k)) & np.uint64(0xFF))
        i = stop
    for k in range(words * 8, n):
        total += buf[k] == NL
    return total


@jit
def first_bad_step(t, unit, prev, step, tol):  # pragma: no cover - compiled
    """Index ``i`` of the first sample whose step from the one before (``prev`` before
    ``t[0]``; NaN for none) is off ``step`` by more than ``tol``, after scaling by ``unit``;
    -1 when every step is good. A NaN anywhere fails (one pass, no temporaries)."""
    last = prev
    for i in range(len(t)):
        x = t[i] * unit
        if i == 0 and np.isnan(prev):
            if np.isnan(x):
                return 0
        elif not abs((x - last) - step) <= tol:
            return i
        last = x
    return -1
