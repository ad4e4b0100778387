"""Vallen AMSY-6/-7 acquisitions (``.pridb`` + ``.tradb`` SQLite pairs) through vallenae.

Either file may be given; its sibling (same stem, other extension) is found next to it.

AE waveforms (tradb)
    One continuous channel ``ch<k>`` per AE channel, built from the channel's transient records
    in TRAI order, each placed at sample ``round(time * fs)`` exactly as
    :meth:`vallenae.io.TraDatabase.read_continuous_wave` does. Samples stay the stored int16 ADC
    codes; ``scale = TR_mV * 1e-3`` (volts per LSB, unit ``"V"``). Gaps between records are
    zero-filled and reported in :attr:`Chunk.gaps` (absolute sample ranges), at most
    :data:`MAX_GAP_S` seconds of them or as many samples as the records hold (more is refused as
    a damaged record time). A record that
    overlaps its predecessor is trimmed: its overlapping head is dropped (the earlier record
    wins; ``attrs["overlap_samples"]`` counts the samples dropped). Records are decoded one at a
    time (``TraDatabase.iread``), never the whole channel.
Parametric inputs (pridb)
    ``PA0``, ``PA1``, ... of the parametric rows become channels of time base ``"parametric"``,
    ``fs = 1/median step``, raw values with ``scale = PA<i>_mV * 1e-3`` (unit ``"V"``).
Start time
    The first date-time marker (``SetType 5``) minus its own time, in the zone of the
    ``"TimeZone: +hh:mm"`` label, converted to UTC.
"""

from __future__ import annotations

import re
import sqlite3
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import FormatError
from aetool.formats import base
from aetool.formats.base import FormatReader, Signal, SourceChannel, SourceHeader

_SQLITE_MAGIC = b"SQLite format 3\x00"
_SIBLING = {".pridb": ".tradb", ".tradb": ".pridb"}
_TZ = re.compile(r"TimeZone:\s*([+-])(\d{1,2}):?(\d{2})")
#: records fetched per query while streaming
_BATCH = 256
#: zero-filled gaps of a channel: at most this long in total, s, or as many samples as its
#: records hold, whichever is more (a continuous recording has none; a record placed 10**6 s
#: late by a damaged time would zero-fill gigabytes)
MAX_GAP_S = 10.0
#: samples per transient record the writer uses (Vallen's continuous mode writes short records)
WRITE_RECORD_SAMPLES = 65536


def _is_sqlite(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(16) == _SQLITE_MAGIC
    except OSError:
        return False


def _check_size(path: Path) -> None:
    """A cut-off SQLite file: its header states the page size and page count.

    SQLite itself only notices truncation when a query happens to touch a missing page.
    """
    with open(path, "rb") as fh:
        head = fh.read(100)
    base.require(path, len(head) == 100, "truncated Vallen database (incomplete SQLite header)")
    page = int.from_bytes(head[16:18], "big")
    page = 65536 if page == 1 else page
    pages = int.from_bytes(head[28:32], "big")
    valid = head[24:28] == head[92:96]  # the page count is only kept when these agree
    size = path.stat().st_size
    base.require(
        path,
        page >= 512 and size % page == 0,
        f"truncated or corrupt Vallen database ({size} bytes, page size {page})",
    )
    if valid and pages:
        base.require(
            path,
            size >= pages * page,
            f"truncated Vallen database ({size} bytes, header says {pages * page})",
        )


def _pair(path: Path) -> tuple[Path, Path | None]:
    """``(tradb, pridb or None)`` for a given path of either kind."""
    path = Path(path)
    suffix = path.suffix.lower()
    base.require(path, suffix in _SIBLING, "expected a .pridb or .tradb file")
    base.check_file(path, _is_sqlite(path), "not a Vallen database (not an SQLite file)")
    _check_size(path)
    sibling = path.with_suffix(_SIBLING[suffix])
    if suffix == ".pridb":
        base.require(path, sibling.is_file(), f"missing sibling {sibling.name} (the AE waveforms)")
        return _pair(sibling)[0], path
    if not sibling.is_file():
        return path, None
    base.require(sibling, sibling.stat().st_size > 0, "file is empty")
    base.require(sibling, _is_sqlite(sibling), "not a Vallen database (not an SQLite file)")
    _check_size(sibling)
    return path, sibling


def _connect(path: Path) -> sqlite3.Connection:
    con = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
    con.execute("PRAGMA query_only = 1")
    return con


@dataclass(frozen=True, eq=False)
class _Transient:
    """A tradb channel: Vallen channel number and, per record in TRAI order, its TRAI, first
    sample (from the channel's start), sample count and head samples dropped as overlap;
    ``gaps`` are the zero-filled ``(start, stop)`` sample ranges between records."""

    chan: int
    trai: np.ndarray
    start: np.ndarray
    count: np.ndarray
    skip: np.ndarray
    gaps: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class _Parametric:
    """A pridb parametric input: its ``ae_data`` column (``"PA0"``, ...)."""

    column: str


@dataclass(frozen=True)
class _Layout:
    """The two databases and where each channel of the header comes from."""

    tradb: Path
    pridb: Path | None
    channels: Mapping[str, _Transient | _Parametric]


@dataclass(frozen=True)
class _Open:
    """The tradb opened by vallenae and a read-only connection to the pridb (if any)."""

    layout: _Layout
    tra: Any
    pri: sqlite3.Connection | None


class VallenReader(
    FormatReader,
    name="vallen",
    extensions=(".pridb", ".tradb"),
    description="Vallen AMSY pridb/tradb (SQLite), via vallenae",
    requires=("vallenae",),
    writable=True,
):
    """Reader and writer of Vallen ``.pridb``/``.tradb`` pairs."""

    def _probe(self, path: Path) -> bool:
        if path.suffix.lower() not in _SIBLING or not _is_sqlite(path):
            return False
        try:
            with _connect(path) as con:
                names = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
            return bool(names & {"tr_data", "ae_data"})
        except sqlite3.Error:
            return False

    # -- header -----------------------------------------------------------------------------

    def _header(self, path: Path, options: Mapping[str, Any]) -> SourceHeader:
        tradb, pridb = _pair(path)
        with base.library_errors(
            tradb, "corrupt Vallen database"
        ):  # sqlite3.DatabaseError, KeyError, ...
            channels, private, attrs = self._tradb_channels(tradb)
        files = [str(tradb)]
        start_time = None
        if pridb is not None:
            with base.library_errors(pridb, "corrupt Vallen database"):
                files.insert(0, str(pridb))
                start_time, zone_note = self._start_time(pridb)
                if zone_note:
                    attrs["start_time_zone"] = zone_note
                par, par_private = self._parametric(pridb, len(channels))
                channels.extend(par)
                private.update(par_private)
        else:
            attrs["warning"] = (
                f"no sibling {tradb.with_suffix('.pridb').name}: no start time, no parametric inputs"
            )
        base.require(
            path, bool(channels), "no AE records or parametric data in the Vallen databases"
        )
        attrs["files"] = files
        return self._source_header(
            path, channels, start_time, attrs, _Layout(tradb, pridb, private)
        )

    def _tradb_channels(
        self, tradb: Path
    ) -> tuple[list[SourceChannel], dict[str, _Transient | _Parametric], dict[str, Any]]:
        from vallenae.io import TraDatabase

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            db = TraDatabase(str(tradb), mode="ro")
        try:
            info = db.globalinfo()
            con = db.connection()
            # the view's Time is what read_continuous_wave positions records by
            rows = con.execute(
                "SELECT v.TRAI, v.Time, v.Samples, v.SampleRate, v.TR_mV, v.Chan, d.Time "
                "FROM view_tr_data v JOIN tr_data d ON d.SetID = v.SetID "
                "WHERE v.Chan IS NOT NULL ORDER BY v.TRAI"
            ).fetchall()
        finally:
            db.close()
        timebase = int(info.get("TimeBase", 0) or 0)
        base.require(
            tradb, timebase > 0, f"TimeBase {timebase} in tr_globalinfo is not a tick rate"
        )
        attrs: dict[str, Any] = {"tradb_timebase": timebase}
        per: dict[int, list[tuple]] = {}
        for row in rows:
            per.setdefault(int(row[5]), []).append(row)
        channels: list[SourceChannel] = []
        private: dict[str, _Transient | _Parametric] = {}
        for chan in sorted(per):
            recs = per[chan]
            name = f"ch{chan}"
            rates = {int(r[3]) for r in recs}
            base.require(
                tradb,
                len(rates) == 1 and min(rates) > 0,
                f"channel {name}: records with sample rates {sorted(rates)} Hz",
            )
            fs = rates.pop()
            factors = {r[4] for r in recs}
            base.require(
                tradb,
                len(factors) == 1 and None not in factors,
                f"channel {name}: records with different or missing TR_mV {sorted(map(str, factors))}",
            )
            tr_mv = float(factors.pop())
            trai = np.array([int(r[0]) for r in recs], dtype=np.int64)
            start = np.array([round(float(r[1]) * fs) for r in recs], dtype=np.int64)
            count = np.array([int(r[2]) for r in recs], dtype=np.int64)
            base.require(tradb, bool(np.all(count >= 0)), f"channel {name}: negative record length")
            if np.any(np.diff(start) < 0):
                raise FormatError(f"{tradb}: channel {name}: records not in time order by TRAI")
            first = int(start[0])
            end = start + count
            # trim overlaps: a record starts no earlier than the end of everything before it
            covered = np.maximum.accumulate(end)
            skip = np.zeros_like(count)
            skip[1:] = np.clip(covered[:-1] - start[1:], 0, count[1:])
            n_total = int(covered[-1] - first)
            gaps: list[tuple[int, int]] = []
            prev_end = first
            for s, e in zip(start.tolist(), end.tolist()):
                if s > prev_end:
                    gaps.append((prev_end - first, s - first))
                prev_end = max(prev_end, e)
            gap_samples = sum(b - a for a, b in gaps)
            allowed = max(int(count.sum()), round(MAX_GAP_S * fs))
            if gap_samples > allowed:
                raise FormatError(
                    f"{tradb}: channel {name}: records leave {gap_samples / fs:.6g} s of gaps to zero-fill "
                    f"in {n_total / fs:.6g} s (at most {MAX_GAP_S:g} s or as many samples as were recorded; "
                    "a record with a damaged time?)"
                )
            ch_attrs: dict[str, Any] = {
                "vallen_channel": chan,
                "tr_mV": tr_mv,
                "records": len(recs),
                "gaps": len(gaps),
                "gap_samples": int(sum(b - a for a, b in gaps)),
                "overlap_samples": int(skip.sum()),
            }
            channels.append(
                SourceChannel(
                    # t0: the first record's own time (as vallenae's time axis), not its rounded
                    # sample position, which serves only to place later records on one grid
                    name=name,
                    dtype="int16",
                    n_samples=n_total,
                    fs_hz=float(fs),
                    t0_s=int(recs[0][6]) / timebase,
                    unit="V",
                    scale=tr_mv * 1e-3,
                    offset=0.0,
                    index=len(channels),
                    attrs={
                        **ch_attrs,
                        "role_hint": "ae",
                    },  # an AE system's transient channels are AE
                )
            )
            private[name] = _Transient(chan, trai, start - first, count, skip, tuple(gaps))
        return channels, private, attrs

    def _start_time(self, pridb: Path) -> tuple[datetime | None, str]:
        with _connect(pridb) as con:
            tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
            if "ae_markers" not in tables:
                return None, ""
            timebase = float(dict(con.execute("SELECT Key, Value FROM ae_globalinfo"))["TimeBase"])
            rows = con.execute(
                "SELECT d.SetType, d.Time, m.Data FROM ae_markers m JOIN ae_data d "
                "ON d.SetID = m.SetID ORDER BY d.SetID"
            ).fetchall()
        tz = None
        for set_type, _, data in rows:
            match = _TZ.search(str(data or ""))
            if set_type == 4 and match:
                sign = -1 if match.group(1) == "-" else 1
                tz = timezone(
                    sign * timedelta(hours=int(match.group(2)), minutes=int(match.group(3)))
                )
                break
        for set_type, ticks, data in rows:
            if set_type == 5 and data:
                try:
                    wall = datetime.strptime(str(data).strip(), "%Y-%m-%d %H:%M:%S")
                except ValueError as exc:
                    raise FormatError(
                        f"{pridb}: date marker {data!r} is not 'YYYY-MM-DD HH:MM:SS'"
                    ) from exc
                wall -= timedelta(seconds=float(ticks or 0) / timebase)
                if tz is None:
                    return wall.replace(tzinfo=UTC), "no TimeZone marker: local time taken as UTC"
                return wall.replace(tzinfo=tz).astimezone(UTC), ""
        return None, "no date-time marker"

    def _parametric(
        self, pridb: Path, first_index: int
    ) -> tuple[list[SourceChannel], dict[str, _Parametric]]:
        with _connect(pridb) as con:
            columns = [r[1] for r in con.execute("PRAGMA table_info(ae_data)")]
            pa = [c for c in columns if re.fullmatch(r"PA\d+", c)]
            if not pa:
                return [], {}
            timebase = float(dict(con.execute("SELECT Key, Value FROM ae_globalinfo"))["TimeBase"])
            times = np.array(
                [
                    r[0]
                    for r in con.execute(
                        "SELECT Time FROM ae_data WHERE SetType == 1 ORDER BY SetID"
                    )
                ],
                dtype=np.float64,
            )
            if times.size < 2:
                return [], {}
            params = {r[1] for r in con.execute("PRAGMA table_info(ae_params)")}
            ids = [
                r[0] for r in con.execute("SELECT DISTINCT ParamID FROM ae_data WHERE SetType == 1")
            ]
            factors: dict[str, set] = {}
            for col in pa:
                key = f"{col}_mV"
                if key in params:
                    q = f'SELECT DISTINCT "{key}" FROM ae_params WHERE ID IN ({",".join("?" * len(ids))})'
                    factors[col] = {r[0] for r in con.execute(q, ids)}
                else:
                    factors[col] = {None}
        t = times / timebase
        d = np.diff(t)
        step = float(np.median(d))
        base.require(
            pridb, step > 0, f"parametric time stamps do not increase (median step {step} s)"
        )
        jitter = float(max(d.max() - step, step - d.min()))
        attrs: dict[str, Any] = {"time_jitter_max_s": jitter}
        if jitter > 0.01 * step:
            attrs["warning"] = (
                f"parametric time stamps not uniform (steps deviate up to "
                f"{jitter:.3g} s from the median {step:.6g} s); not resampled"
            )
        channels: list[SourceChannel] = []
        private: dict[str, _Parametric] = {}
        for col in pa:
            fac = factors[col]
            base.require(
                pridb,
                len(fac) == 1,
                f"parametric {col}: several {col}_mV factors {sorted(map(str, fac))}",
            )
            mv = fac.pop()
            scale, unit = (float(mv) * 1e-3, "V") if mv is not None else (1.0, "")
            channels.append(
                SourceChannel(
                    name=col,
                    dtype="float64",
                    n_samples=int(t.size),
                    fs_hz=base.rate_from_step(step),
                    t0_s=float(t[0]),
                    unit=unit,
                    scale=scale,
                    index=first_index + len(channels),
                    timebase="parametric",
                    attrs={**attrs, "source": "pridb parametric"},
                )
            )
            private[col] = _Parametric(col)
        return channels, private

    # -- samples ----------------------------------------------------------------------------

    @contextmanager
    def _open(self, header: SourceHeader) -> Iterator[_Open]:
        from vallenae.io import TraDatabase

        layout: _Layout = header.private
        with base.library_errors(layout.tradb, "cannot open"):
            tra = TraDatabase(str(layout.tradb), mode="ro")
        try:
            with base.library_errors(layout.pridb or layout.tradb, "cannot open"):
                pri = _connect(layout.pridb) if layout.pridb is not None else None
            try:
                yield _Open(layout, tra, pri)
            finally:
                if pri is not None:
                    pri.close()
        finally:
            tra.close()

    def _gaps(self, header: SourceHeader, channel: SourceChannel) -> tuple[tuple[int, int], ...]:
        src = header.private.channels[channel.name]
        return src.gaps if isinstance(src, _Transient) else ()

    def _read(self, state: _Open, channel: SourceChannel, start: int, stop: int) -> np.ndarray:
        src = state.layout.channels[channel.name]
        if isinstance(src, _Parametric):
            return self._read_par(state, src, channel.name, start, stop)
        return self._read_tra(state, src, channel.name, start, stop)

    def _read_tra(
        self, state: _Open, p: _Transient, name: str, start: int, stop: int
    ) -> np.ndarray:
        """Samples ``start:stop``: zeros, overwritten by the records that cover them, which are
        decoded in batches of :data:`_BATCH`, one record at a time."""
        out = np.zeros(stop - start, dtype=np.int16)
        rs, cnt, skip = p.start, p.count, p.skip
        lo = int(np.searchsorted(rs + cnt, start, side="right"))
        hi = int(np.searchsorted(rs, stop, side="left"))
        tra_path = state.layout.tradb
        for b in range(lo, hi, _BATCH):
            wanted = p.trai[b : min(hi, b + _BATCH)].tolist()
            index = {t: i for i, t in zip(range(b, b + len(wanted)), wanted)}
            got = 0
            with base.library_errors(tra_path, f"cannot decode channel {name!r}"):
                for rec in state.tra.iread(trai=wanted, raw=True):
                    i = index.get(int(rec.trai))
                    if i is None or int(rec.channel) != p.chan:
                        continue
                    data = np.asarray(rec.data)
                    if data.size != cnt[i]:
                        raise FormatError(
                            f"{tra_path}: TRAI {rec.trai}: {data.size} samples decoded, "
                            f"{cnt[i]} declared (corrupt record)"
                        )
                    got += 1
                    r0 = int(rs[i] + skip[i])  # trimmed overlap
                    a, e = max(r0, start), min(int(rs[i] + cnt[i]), stop)
                    if e > a:
                        out[a - start : e - start] = data[a - int(rs[i]) : e - int(rs[i])]
            if got != len(wanted):
                raise FormatError(f"{tra_path}: channel {name!r}: records missing from the file")
        return out

    def _read_par(
        self, state: _Open, p: _Parametric, name: str, start: int, stop: int
    ) -> np.ndarray:
        pridb = state.layout.pridb
        if state.pri is None or pridb is None:
            raise FormatError(f"{state.layout.tradb}: {name!r}: no pridb to read it from")
        with base.library_errors(pridb, f"cannot read {name!r}"):
            rows = state.pri.execute(
                f'SELECT "{p.column}" FROM ae_data WHERE SetType == 1 ORDER BY SetID '
                "LIMIT ? OFFSET ?",
                (stop - start, start),
            ).fetchall()
        data = np.array([np.nan if r[0] is None else r[0] for r in rows], dtype=np.float64)
        if data.size != stop - start:
            raise FormatError(f"{pridb}: {name!r}: {data.size} rows for {start}:{stop}")
        return data

    # -- writer -----------------------------------------------------------------------------

    def write(
        self, path: Path, signals: Sequence[Signal], start_time: datetime | None = None
    ) -> list[Path]:
        """Write int16 AE ``signals`` as a new pridb/tradb pair with vallenae.

        Parametric inputs are not written (vallenae's fresh pridb has no PA columns or
        ``PA<i>_mV`` factors).

        Parameters
        ----------
        path : Path
            Either name of the pair (``x.pridb`` or ``x.tradb``); both are (re)created.
        signals : sequence of Signal
            int16 ADC codes with ``offset`` 0, ``scale`` in V per LSB and an integer rate [Hz].
            Each becomes Vallen channel 1, 2, ... (read back as ``ch1``, ``ch2``, ...) in
            gap-free records of :data:`WRITE_RECORD_SAMPLES` samples (``TR_mV = scale*1e3``),
            TRAI in time order over all channels.
        start_time : datetime or None
            The pridb's date-time marker (1 s resolution; the sub-second part goes into the
            record times), with Resume and TimeZone (UTC) markers.

        Returns
        -------
        list of Path
            The pridb and the tradb.
        """
        from vallenae.io import MarkerRecord, PriDatabase, SetType, TraDatabase, TraRecord

        path = Path(path)
        if path.suffix.lower() not in _SIBLING:
            raise ValueError(f"{path}: expected a .pridb or .tradb name")
        tra_path, pri_path = path.with_suffix(".tradb"), path.with_suffix(".pridb")
        if not signals:
            raise ValueError("no signals to write")
        for sig in signals:
            if sig.data.dtype != np.int16:
                raise ValueError(
                    f"signal {sig.name!r}: Vallen stores int16 ADC codes, got {sig.data.dtype}"
                )
            if sig.offset != 0.0 or sig.scale <= 0:
                raise ValueError(f"signal {sig.name!r}: needs offset 0 and scale > 0 (V per LSB)")
            if sig.fs_hz <= 0 or sig.fs_hz != int(sig.fs_hz):
                raise ValueError(f"signal {sig.name!r}: Vallen needs an integer sample rate in Hz")
        for p in (tra_path, pri_path):
            if p.exists():
                p.unlink()  # vallenae refuses to create over an existing file
        frac = 0.0
        wall = None
        if start_time is not None:
            utc = (
                start_time.astimezone(UTC) if start_time.tzinfo else start_time.replace(tzinfo=UTC)
            )
            wall = utc.replace(microsecond=0)
            frac = utc.microsecond * 1e-6
        records = []
        for k, sig in enumerate(signals, start=1):
            fs = int(sig.fs_hz)
            for a in range(0, len(sig.data), WRITE_RECORD_SAMPLES):
                records.append((frac + a / fs, k, fs, sig.data[a : a + WRITE_RECORD_SAMPLES]))
        records.sort(key=lambda r: (r[0], r[1]))
        with TraDatabase(str(tra_path), mode="rwc") as tra:
            con = tra.connection()
            with con:
                for k, sig in enumerate(signals, start=1):
                    con.execute(
                        'INSERT INTO tr_params (ID, SetupID, Chan, "ADC_µV", TR_mV) VALUES (?,?,?,?,?)',
                        (k, 1, k, sig.scale * 1e6, sig.scale * 1e3),
                    )
            tra._parameter_table_cached = None  # vallenae cached the still empty table
            for trai, (t, k, fs, data) in enumerate(records, start=1):
                # TraDatabase.write encodes volts back to int16 with TR_mV (rint): exact for
                # every int16 code, float32 resolves them with room to spare
                volts = data.astype(np.float64) * signals[k - 1].scale
                tra.write(
                    TraRecord(
                        time=t,
                        channel=k,
                        param_id=k,
                        pretrigger=0,
                        threshold=0.0,
                        samplerate=fs,
                        samples=len(data),
                        data=volts,
                        trai=trai,
                    )
                )
        with PriDatabase(str(pri_path), mode="rwc") as pri:
            con = pri.connection()
            with con:
                for k, sig in enumerate(signals, start=1):
                    con.execute(
                        'INSERT INTO ae_params (ID, SetupID, Chan, "ADC_µV") VALUES (?,?,?,?)',
                        (k, 1, k, sig.scale * 1e6),
                    )
            pri.write_marker(
                MarkerRecord(time=0.0, set_type=SetType.LABEL, data="Resume", number=1)
            )
            if wall is not None:
                pri.write_marker(
                    MarkerRecord(
                        time=0.0, set_type=SetType.DATETIME, data=wall.strftime("%Y-%m-%d %H:%M:%S")
                    )
                )
                pri.write_marker(
                    MarkerRecord(
                        time=0.0, set_type=SetType.LABEL, data="TimeZone: +00:00 (UTC)", number=2
                    )
                )
        return [pri_path, tra_path]
