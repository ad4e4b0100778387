"""The compiled text parser: numbers against Python's float(), files against pandas.read_csv."""

from __future__ import annotations

import math
import random
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aetool.errors import FormatError
from aetool.formats import _textparse as kernel
from aetool.formats import textstream
from aetool.formats.text import TextReader

# ---------------------------------------------------------------------------- conversion


def convert(w: int, q: int) -> float | None:
    ok, value = kernel.decimal_to_float(np.uint64(w), q)
    return float(value) if ok else None


def test_eisel_lemire_equals_float_on_random_significands():
    """Every decided conversion equals CPython's correctly rounded float() (David Gay's dtoa)."""
    rng = random.Random(20261212)
    for trial in range(200_000):
        digits = rng.randint(1, 19)
        w = rng.randint(1, 10**digits - 1)
        q = rng.randint(-30, 30) if trial % 2 else rng.randint(-345, 310)
        got = convert(w, q)
        if got is None:  # undecided only where the result is subnormal or vanishes
            assert float(f"{w}e{q}") < 2.3e-308, (w, q)
        else:
            assert got == float(f"{w}e{q}"), (w, q)


def test_repr_of_random_doubles_round_trips():
    """The 17-digit strings a Python or pandas export writes read back to the same bits."""
    rng = np.random.default_rng(5)
    values = rng.standard_normal(20_000) * 10.0 ** rng.integers(-300, 300, 20_000)
    for x in values:
        mantissa, _, exp = repr(float(abs(x))).partition("e")
        whole, _, frac = mantissa.partition(".")
        got = convert(int(whole + frac), int(exp or 0) - len(frac))
        assert got is None or got == abs(x), repr(x)


@pytest.mark.parametrize(
    "text",
    [
        "9007199254740993",  # 2**53 + 1: halfway, rounds to even (down)
        "9007199254740995",  # halfway, rounds to even (up)
        "9007199254740994",
        "1.7976931348623157e308",  # largest double
        "1.7976931348623158e308",  # still rounds to it
        "1.7976931348623159e308",  # overflows to inf
        "2.2250738585072014e-308",  # smallest normal
        "0.1",
        "1e23",  # the classic case x87 gets wrong
        "8.988465674311579e+307",
        "4.35679790141e-310",  # subnormal: left to float()
        "123456789012345678e-5",
        "1e-400",
        "1e400",
    ],
)
def test_hard_cases(text: str):
    mantissa, _, exp = text.partition("e")
    whole, _, frac = mantissa.partition(".")
    got = convert(int(whole + frac), int(exp or 0) - len(frac))
    if got is not None:
        assert got == float(text)
    else:  # undecided only for subnormal or vanishing results
        assert float(text) < 2.3e-308


# ---------------------------------------------------------------------------- the row kernel


def parse(text: str, n_cols: int, sep: str | None = ",", dec: str = ".", usecols=None):
    """Run parse_rows over ``text``; returns (status, rows, values, slow fields fixed)."""
    data = np.frombuffer(text.encode("latin-1") + b"\0" * 8, dtype=np.uint8).copy()
    end = len(data) - 8
    usecols = list(range(n_cols)) if usecols is None else usecols
    colmap = np.full(n_cols, -1, dtype=np.int64)
    colmap[usecols] = np.arange(len(usecols))
    out = np.full((len(usecols), 64), -999.0)
    slow = np.empty((4, 4), dtype=np.int64)
    status, pos, row, nslow = kernel.parse_rows(
        data,
        0,
        end,
        kernel.WHITESPACE if sep is None else ord(sep),
        ord(dec),
        colmap,
        out,
        0,
        64,
        slow,
        0,
    )
    for start, stop, k, r in slow[:nslow]:
        out[k, r] = float(data[start:stop].tobytes().decode().strip().replace(dec, "."))
    return status, pos, row, out[:, :row]


def test_plain_rows_crlf_blanks_and_empty_fields():
    status, _, rows, out = parse("1,2.5,-3e2\r\n 4 , ,6\n\n7,8\n,,\n", 3)
    assert status == kernel.DONE and rows == 5
    nan = np.nan
    expected = [[1, 2.5, -300], [4, nan, 6], [nan, nan, nan], [7, 8, nan], [nan, nan, nan]]
    np.testing.assert_array_equal(out.T, expected)


def test_words_pandas_knows_and_signs_of_zero():
    status, _, rows, out = parse("nan,NaN,-nan,inf,-Infinity,INF,-0,0.000\n", 8)
    assert status == kernel.DONE and rows == 1
    v = out[:, 0]
    assert np.isnan(v[:3]).all() and list(v[3:6]) == [np.inf, -np.inf, np.inf]
    assert math.copysign(1, v[6]) == -1 and v[7] == 0


@pytest.mark.parametrize("line", ['"1",2', "NA,2", "+nan,1", "1e,2", "1.5x,2", "0x10,2", "1\r2"])
def test_anything_else_is_left_to_pandas(line: str):
    status, pos, rows, _ = parse("1,1\n" + line + "\n3,3\n", 2)
    assert (status, pos, rows) == (kernel.FOREIGN, 4, 1)  # stops at the start of that line


def test_too_many_fields_stops_at_the_line():
    status, pos, rows, _ = parse("1,2\n3,4,5\n", 2)
    assert (status, pos, rows) == (kernel.TOO_MANY, 4, 1)


def test_whitespace_decimal_comma_and_columns_not_wanted():
    _, _, _, out = parse("  1   2\t3\n4 5 6  \n", 3, sep=None)
    np.testing.assert_array_equal(out.T, [[1, 2, 3], [4, 5, 6]])
    _, _, _, out = parse("1,5;-2,25;x\n", 3, sep=";", dec=",", usecols=[0, 1])
    np.testing.assert_array_equal(out.T, [[1.5, -2.25]])  # the word is in a column not read


def test_long_significands_go_to_float():
    text = "0.000123456789012345678901,12345678901234567890123\n"
    status, _, _, out = parse(text, 2)
    assert status == kernel.DONE
    assert list(out[:, 0]) == [float(f) for f in text.strip().split(",")]


def test_full_list_of_slow_fields_resumes():
    text = "".join(f"1.{'3' * 25},{i}\n" for i in range(6))  # six slow fields, room for four
    status, pos, rows, _ = parse(text, 2)
    assert status == kernel.SLOW_FULL and rows == 4 and pos == text.index("1.", 4 * 30)


# ---------------------------------------------------------------------------- whole files


def number_token(draw_float: float, style: int) -> str:
    if style == 0:
        return repr(draw_float)
    if style == 1:
        return f"{draw_float:.6e}"
    if style == 2:
        return f"{draw_float:.4f}"
    if style == 3:
        return str(int(draw_float))
    return f"{draw_float:.9g}"


tokens = st.one_of(
    st.builds(
        number_token,
        st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12),
        st.integers(0, 4),
    ),
    st.sampled_from(["", "nan", "-inf", "inf", " 7.5", "8 ", "+3", "NA", "1e-320", "-0"]),
)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    rows=st.lists(st.lists(tokens, min_size=3, max_size=3), min_size=1, max_size=60),
    sep=st.sampled_from([",", ";", "\t"]),
    crlf=st.booleans(),
    block=st.sampled_from([64, 1 << 20]),
)
def test_file_reads_as_pandas_reads_it(tmp_path_factory, monkeypatch, rows, sep, crlf, block):
    """Any mix of numbers, words pandas knows (NA), blanks and line ends, across block
    boundaries: the same values as pandas.read_csv (to the last bit but for pandas' own
    rounding of 17-digit numbers), the same NaNs."""
    rows[-1][0] = rows[-1][0] or "1"  # a blank last line is no row (as the reader counts)
    nl = "\r\n" if crlf else "\n"
    text = nl.join(["a" + sep + "b" + sep + "c"] + [sep.join(r) for r in rows]) + nl
    path = tmp_path_factory.mktemp("csv") / "f.csv"
    path.write_bytes(text.encode())
    monkeypatch.setattr(textstream, "BLOCK_BYTES", block)
    reader = TextReader()
    header = reader.read_header(path, {"time": {"fs_hz": 1.0}})
    got = np.array([reader.read_range(header, name, 0, len(rows)) for name in "abc"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = pd.read_csv(path, sep=sep, dtype=np.float64, skip_blank_lines=False).to_numpy().T
    np.testing.assert_array_equal(np.isnan(got), np.isnan(ref))
    np.testing.assert_allclose(got, ref, rtol=2.3e-16, atol=0)  # pandas' own rounding: 1 ulp
    for k, name in enumerate("abc"):
        streamed = np.concatenate([c.data for c in reader.iter_chunks(header, [name])])
        np.testing.assert_array_equal(streamed, got[k])


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    rows=st.lists(
        st.lists(tokens.filter(lambda t: t.strip() == t and t), min_size=3, max_size=3),
        min_size=1,
        max_size=60,
    ),
    blanks=st.lists(st.sampled_from([" ", "  ", "\t", " \t "]), min_size=4, max_size=4),
)
def test_whitespace_delimited_file_reads_as_pandas_reads_it(tmp_path_factory, rows, blanks):
    """Runs of blanks as the delimiter, blanks at the start and end of lines."""
    lead, sep, sep2, trail = blanks
    lines = [lead + sep.join(r[:2]) + sep2 + r[2] + trail for r in rows]
    path = tmp_path_factory.mktemp("txt") / "f.txt"
    path.write_text("a b c\n" + "\n".join(lines) + "\n")
    reader = TextReader()
    header = reader.read_header(path, {"time": {"fs_hz": 1.0}})
    assert header.attrs["delimiter"] == "whitespace"
    got = np.array(
        [np.concatenate([c.data for c in reader.iter_chunks(header, [n])]) for n in "abc"]
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = pd.read_csv(path, sep=r"\s+", dtype=np.float64).to_numpy().T
    np.testing.assert_array_equal(np.isnan(got), np.isnan(ref))
    np.testing.assert_allclose(got, ref, rtol=2.3e-16, atol=0)


def test_blocks_equal_one_pass_and_long_lines(tmp_path: Path, monkeypatch):
    """Block boundaries anywhere (tiny blocks, a line longer than a block) change nothing."""
    rng = np.random.default_rng(1)
    values = rng.standard_normal((5000, 4))
    lines = [",".join(repr(float(v)) for v in row) for row in values]
    lines[1234] = ",".join(["1" + "0" * 300 + ".5"] * 3 + ["2"])  # a 1 KB line
    values[1234] = [float("1" + "0" * 300 + ".5")] * 3 + [2.0]
    path = tmp_path / "f.csv"
    path.write_text("w,x,y,z\n" + "\n".join(lines) + "\n")
    reader = TextReader()
    header = reader.read_header(path, {"time": {"fs_hz": 1.0}})
    for block in (256, 4096, 1 << 20):
        monkeypatch.setattr(textstream, "BLOCK_BYTES", block)
        got = {}
        for chunk in reader.iter_chunks(header):
            got.setdefault(chunk.channel, []).append(chunk.data)
        for k, name in enumerate("wxyz"):
            np.testing.assert_array_equal(np.concatenate(got[name]), values[:, k])


def test_errors_name_the_line(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(textstream, "BLOCK_BYTES", 64)
    path = tmp_path / "f.csv"
    lines = ["t,a"] + [f"{i},{i}" for i in range(100)]
    lines[57] = "56,5,6"
    path.write_text("\n".join(lines) + "\n")
    reader = TextReader()
    header = reader.read_header(path, {"time": {"fs_hz": 1.0}})
    with pytest.raises(FormatError, match=r"line 58 has more than the 2 fields"):
        list(reader.iter_chunks(header))
    lines[57] = "56,abc"
    path.write_text("\n".join(lines) + "\n")
    header = reader.read_header(path, {"time": {"fs_hz": 1.0}})
    with pytest.raises(FormatError, match=r"line 5\d on .*abc"):
        list(reader.iter_chunks(header))


def test_kernels_run_as_plain_python():
    """AETOOL_NO_JIT runs the same code uncompiled (for pdb): it must give the same numbers."""
    for w, q in [(123, -2), (12345678901234567, -20), (9007199254740993, 0), (5, 300)]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # uint64 wrap-around is intended
            assert kernel.decimal_to_float.py_func(np.uint64(w), q) == kernel.decimal_to_float(
                np.uint64(w), q
            )


JUNK = [
    b"\0",
    b'"',
    b"\r",
    b"\n",
    b",",
    b"\t",
    b" ",
    b"e",
    b"-",
    b".",
    b"nan",
    b"inf",
    b"9" * 40,
    b"1e999",
    b"\xff",
    b"NA",
]


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    edits=st.lists(
        st.tuples(st.integers(0, 3), st.floats(0, 1), st.sampled_from(JUNK), st.integers(1, 40)),
        min_size=1,
        max_size=5,
    ),
    block=st.sampled_from([64, 1 << 20]),
)
def test_damaged_text_is_a_clean_error_or_what_pandas_reads(
    tmp_path_factory, monkeypatch, edits, block
):
    """Flipped bits, inserted junk, cut lines: a one-line FormatError, or the values pandas
    reads from the same damaged file with the same dialect — never a crash (the kernels have
    no bounds checks, so this is what guards them)."""
    rng = np.random.default_rng(3)
    lines = ["time_s,AE,Enc"] + [
        f"{i / 1e5!r},{rng.standard_normal()!r},{i % 2 * 5}" for i in range(400)
    ]
    data = bytearray(("\n".join(lines) + "\n").encode())
    for op, where, junk, length in edits:
        if not data:
            break
        pos = int(where * (len(data) - 1))
        if op == 0:
            data[pos] ^= 0x20
        elif op == 1:
            data[pos:pos] = junk
        elif op == 2:
            del data[pos : pos + length]
        else:
            del data[max(pos, 1) :]
    path = tmp_path_factory.mktemp("bad") / "f.csv"
    path.write_bytes(bytes(data))
    monkeypatch.setattr(textstream, "BLOCK_BYTES", block)
    reader = TextReader()
    try:
        header = reader.read_header(path)
        got = {c.name: [] for c in header.channels}
        for chunk in reader.iter_chunks(header):
            got[chunk.channel].append(chunk.data)
    except FormatError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
        return
    info = header.private.info
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = pd.read_csv(
                path,
                sep=info["sep"] or r"\s+",
                decimal=info["decimal"],
                skiprows=info["preamble"],
                header=0 if info["header"] else None,
                dtype=np.float64,
                skip_blank_lines=False,
                encoding=info["encoding"],
            )
    except Exception:
        return  # pandas refuses what we read: nothing to compare with
    for ch in header.channels:
        values = np.concatenate(got[ch.name])
        expected = ref.iloc[: len(values), ch.index].to_numpy()
        np.testing.assert_allclose(values, expected, rtol=2.3e-16, atol=0)


def test_a_line_without_end_is_refused_not_buffered(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(textstream, "BLOCK_BYTES", 1024)
    monkeypatch.setattr(textstream, "MAX_LINE_BYTES", 64 << 10)
    path = tmp_path / "f.csv"
    path.write_bytes(b"a,b\n1,2\n3," + b"4" * (200 << 10) + b"\n5,6\n")
    reader = TextReader()
    header = reader.read_header(path, {"time": {"fs_hz": 1.0}})
    with pytest.raises(FormatError, match=r"f\.csv: no line end in the \d+ bytes after byte 8"):
        list(reader.iter_chunks(header))


def test_newline_count_matches_numpy_at_every_offset_and_length():
    """The word-at-a-time count agrees with a plain comparison, also for slices that start off
    an 8-byte boundary, lengths short of a word, and runs of newlines that fill a lane."""
    from aetool.formats import _textparse as kernel

    rng = np.random.default_rng(5)
    alphabet = np.array([10, 11, 0, 9, 138, 255, 0x8A, 13], dtype=np.uint8)
    for length in (0, 1, 7, 8, 9, 2039, 2040, 2041, 5000):
        data = rng.choice(alphabet, length)
        for offset in range(min(9, length + 1)):
            part = data[offset:]
            for n in {part.size, max(0, part.size - 3)}:
                assert kernel.count_newlines(part, n) == int((part[:n] == 10).sum())
    only_newlines = np.full(255 * 8 * 3 + 5, 10, dtype=np.uint8)
    assert kernel.count_newlines(only_newlines, only_newlines.size) == only_newlines.size
