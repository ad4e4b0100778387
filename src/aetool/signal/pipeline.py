"""The processing pipeline of ``aetool process``: configuration (TOML) and one streamed run.

One pass over the AE channel, in blocks of ``chunk_samples``:
raw block → clipping check → high-pass (zero-phase, streamed) → wavelet denoising (overlapping
blocks) → (a) RMS per crank-angle bin and cycle, (b) STFT segments mapped to crank angle.
With ``threads = true`` the three stages (read + high-pass, denoising, products) run in their
own threads, two blocks apart (the libraries release the GIL): results are identical.
Memory is bounded by a few blocks plus the products (cycles × bins), whatever the recording's
length. Before it: crank angle θ(t) from the encoder (also streamed). After it: events in the
crank-angle windows, the pressure and speed on the angle grid, and the combustion analysis of
the pressure (:mod:`aetool.engine.combustion`: pegging, IMEP, heat release, CA10/50/90).

The AE pass (:func:`ae_pass`) covers a :class:`Span` of samples: the whole recording here, or
one time block of a long recording on a cluster (:mod:`aetool.signal.blocks`), whose partial
products are merged and finished by the same :func:`finish_run`.

A recording without an AE channel (encoder + pressure, as many test benches record) gets the
crank angle, the speed per revolution, the pressure per cycle and the combustion analysis; the
AE products are skipped with one line saying why (``ProcessResult.skipped``).

Every step appends ``{"step", "parameters", "aetool_version"}`` (with the library versions in
``parameters``) to the result's history, after it has succeeded.

The configuration file's every key and default is documented in
the shipped template ``aetool/data/pipeline.toml`` (:func:`aetool.resources.pipeline_template`).
"""

from __future__ import annotations

import contextlib
import html
import itertools
import math
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from aetool._cores import usable_cores
from aetool.config import OMIT, Checked, Document, Key, Table, check_keys, read_text, setting_error
from aetool.errors import InputError, StoreError
from aetool.progress import progress as progress_bar
from aetool.provenance import history_entry
from aetool.recording import Channel, Recording
from aetool.signal._stream import threaded
from aetool.signal.angle import CycleMatrix, EnergyBinner, bins_per_cycle, speed_matrix
from aetool.signal.crank import DECODE_KEYS, CrankAngle, CrankSettings, crank_angle
from aetool.signal.denoise import (
    METHODS,
    MODES,
    SIGMA_MODES,
    DenoiseSettings,
    block_margin,
    denoise_blocks,
)
from aetool.signal.events import EventResult, EventSettings, detect_events
from aetool.signal.filters import design_highpass, highpass_blocks, lookahead_samples
from aetool.signal.resample import angle_grid
from aetool.signal.spectral import AngleSpectrum, StftStream, make_stft
from aetool.wheel import WHEEL_KEYS

DEFAULT_CHUNK = 1 << 20

#: default time-block length of a cluster run (``aetool process --block-s``), s of AE signal:
#: long enough that a block's extra reading and filtering (about one ``chunk_samples`` block
#: of lookahead) costs a few per cent, short enough that a recording of minutes spreads over
#: the workers
DEFAULT_BLOCK_S = 30.0


#: documented bounds of the settings whose size sets the work and memory of a run (values
#: outside them would ask for gigabytes: ``n_boot = 1e8`` bootstrap resamples, a 1e8-sample STFT
#: segment, 1e-9° bins); checked when a configuration is loaded, inclusive, with units
BOUNDS: dict[tuple[str, str], tuple[float, float, str]] = {
    ("events", "n_boot"): (10, 100_000, "resamples"),
    ("events", "baseline_deg"): (0.1, 360.0, "deg"),
    ("stft", "nperseg"): (8, 1 << 16, "samples"),
    ("stft", "hop"): (1, 1 << 16, "samples"),
    ("stft", "bin_deg"): (0.1, 90.0, "deg"),
    ("angle", "bin_deg"): (0.01, 90.0, "deg"),
    ("angle", "channel_bin_deg"): (0.01, 90.0, "deg"),
    ("denoise", "level"): (1, 20, "levels"),
    ("clipping", "min_run"): (1, 1 << 20, "samples"),
}


def _bounded(section: str, name: str, kind: str = "number") -> Key:
    lo, hi, unit = BOUNDS[(section, name)]
    return Key(name, kind, lo=lo, hi=hi, unit=unit)


def _whole_bins(section: str, key: str, value: float) -> None:
    try:
        bins_per_cycle(value)
    except InputError:
        raise setting_error(
            "", section, key, value, "expected > 0 deg dividing 720° into whole bins"
        ) from None


HIGHPASS_KEYS = (
    Key("enabled", "boolean"),
    Key("cutoff_hz", "number", lo=0.0, lo_open=True),
    Key("order", "integer", lo=1, hi=16),
    Key("zero_phase", "boolean"),
)
DENOISE_KEYS = (
    Key("enabled", "boolean"),
    Key("wavelet", "string"),
    _bounded("denoise", "level", "integer"),
    Key("method", "string", choices=METHODS),
    Key("mode", "string", choices=MODES),
    Key("sigma_mode", "string", choices=SIGMA_MODES),
    Key("sigma", "number", None, lo=0.0, lo_open=True, unit="signal unit"),
    Key("threshold", "number", None, lo=0.0, unit="signal unit"),
)
ANGLE_KEYS = (_bounded("angle", "bin_deg"), _bounded("angle", "channel_bin_deg"))
STFT_KEYS = (
    Key("enabled", "boolean"),
    _bounded("stft", "nperseg", "integer"),
    _bounded("stft", "hop", "integer"),
    Key("window", "string"),
    _bounded("stft", "bin_deg"),
    Key("bands_hz", "pairs", lo=0.0),
)
EVENT_KEYS = (
    Key("windows", "pairs", lo=0.0, hi=720.0, unit="deg"),
    _bounded("events", "baseline_deg"),
    Key("min_snr_db", "number", unit="dB"),
    _bounded("events", "n_boot", "integer"),
    Key("ci", "number", lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    Key("seed", "integer", lo=0),
    Key("statistic", "string", choices=("mean", "median")),
)
CLIPPING_KEYS = (
    _bounded("clipping", "min_run", "integer"),
    Key("warn_fraction", "number", lo=0.0, hi=1.0, hi_open=True),
)
PIPELINE_KEYS = (
    Key("chunk_samples", "integer", lo=4096, hi=1 << 30, expected="4096–2**30 samples"),
    Key("channel", "string"),
    Key("dtype", "string", choices=("float32", "float64")),
    Key("threads", "boolean"),
)
#: the pipeline's ``[crank]`` table: overrides of the recording's wheel and decoding settings
CRANK_KEYS = tuple(
    replace(k, default=OMIT) for k in (*WHEEL_KEYS, *DECODE_KEYS) if k.name != "chunk_samples"
)


def _optional(keys: tuple[Key, ...]) -> tuple[Key, ...]:
    """The keys as a file gives them: each may be left out (the dataclass default applies)."""
    return tuple(replace(k, default=OMIT) for k in keys)


@dataclass(frozen=True)
class HighpassConfig(Checked, table="highpass", keys=HIGHPASS_KEYS):
    """``[highpass]``: Butterworth high-pass (see :mod:`aetool.signal.filters`).

    Attributes
    ----------
    enabled : bool
        Apply the filter.
    cutoff_hz : float
        −3 dB corner, Hz (> 0).
    order : int
        Butterworth order, 1–16.
    zero_phase : bool
        Filter forward and backward (no phase shift of the bursts).
    """

    enabled: bool = True
    cutoff_hz: float = 100e3
    order: int = 4
    zero_phase: bool = True


@dataclass(frozen=True)
class DenoiseConfig(DenoiseSettings):
    """``[denoise]``: the denoiser's own settings (:class:`DenoiseSettings`: wavelet, level,
    rules, known σ or threshold) and whether the stage runs.

    Attributes
    ----------
    enabled : bool
        Apply the wavelet shrinkage.
    """

    enabled: bool = True
    #: a fixed depth: the pipeline's block margins and gap masks are sized by it
    level: int = 5

    def __post_init__(self) -> None:
        check_keys(self, "denoise", DENOISE_KEYS)
        super().__post_init__()  # the wavelet and the method/mode combination

    def settings(self) -> DenoiseSettings:
        """The denoiser's settings without the on/off switch.

        Returns
        -------
        DenoiseSettings
            The same wavelet, level, rules, σ and threshold.
        """
        return DenoiseSettings(**{f.name: getattr(self, f.name) for f in fields(DenoiseSettings)})


@dataclass(frozen=True)
class AngleConfig:
    """``[angle]``: crank-angle grids.

    Attributes
    ----------
    bin_deg : float
        Bin of the AE RMS per crank angle, deg (dividing 720°).
    channel_bin_deg : float
        Bin of the pressure and speed per crank angle, deg (dividing 720°).
    """

    bin_deg: float = 0.1
    channel_bin_deg: float = 1.0

    def __post_init__(self) -> None:
        check_keys(self, "angle", ANGLE_KEYS)
        for key in ("bin_deg", "channel_bin_deg"):
            _whole_bins("angle", key, getattr(self, key))


@dataclass(frozen=True)
class StftConfig:
    """``[stft]``: spectrogram settings.

    Attributes
    ----------
    nperseg, hop : int
        Segment length and step, samples (hop ≤ nperseg).
    window : str
        SciPy window name.
    bin_deg : float
        Crank-angle bin of the cycle-averaged spectrogram, deg (dividing 720°).
    bands_hz : tuple of (float, float)
        Frequency bands whose energy is kept per angle, Hz.
    enabled : bool
        Compute the spectrogram at all.
    """

    enabled: bool = True
    nperseg: int = 1024
    hop: int = 1024
    window: str = "hann"
    bin_deg: float = 5.0
    bands_hz: tuple[tuple[float, float], ...] = ((100e3, 300e3), (300e3, 500e3))

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "bands_hz", tuple((float(lo), float(hi)) for lo, hi in self.bands_hz)
        )
        check_keys(self, "stft", STFT_KEYS)
        if not self.hop <= self.nperseg:
            raise setting_error(
                "", "stft", "hop", self.hop, f"expected 1 ≤ hop ≤ nperseg = {self.nperseg} samples"
            )
        _whole_bins("stft", "bin_deg", self.bin_deg)


@dataclass(frozen=True)
class ClippingConfig(Checked, table="clipping", keys=CLIPPING_KEYS):
    """``[clipping]``: detection of a saturated AE channel.

    Attributes
    ----------
    min_run : int
        Equal samples in a row at an extreme that make a flat top (float channels), samples.
    warn_fraction : float
        Clipped fraction above which a warning is given, 0 ≤ x < 1.
    """

    min_run: int = 3
    warn_fraction: float = 0.0


@dataclass(frozen=True)
class PipelineConfig:
    """The whole pipeline configuration (``aetool/data/pipeline.toml``).

    Attributes
    ----------
    chunk_samples : int
        Samples per streamed block, 4096–2**30.
    channel : str
        AE channel name; empty: the recording's ``ae`` role.
    dtype : str
        ``"float32"`` or ``"float64"`` after the high-pass.
    threads : bool
        Run the stages on their own threads, where this process may use more than one core
        (:func:`aetool._cores.usable_cores`; a local cluster's workers may use one each).
    crank : Mapping
        Overrides of the recording's ``[crank]`` table (:class:`CrankSettings` fields).
    highpass, denoise, angle, stft, events, clipping
        The sections.
    """

    chunk_samples: int = DEFAULT_CHUNK
    channel: str = ""
    dtype: str = "float32"
    threads: bool = True
    crank: Mapping[str, Any] = field(default_factory=dict)
    highpass: HighpassConfig = field(default_factory=HighpassConfig)
    denoise: DenoiseConfig = field(default_factory=DenoiseConfig)
    angle: AngleConfig = field(default_factory=AngleConfig)
    stft: StftConfig = field(default_factory=StftConfig)
    events: EventSettings = field(default_factory=EventSettings)
    clipping: ClippingConfig = field(default_factory=ClippingConfig)

    def __post_init__(self) -> None:
        check_keys(self, "pipeline", PIPELINE_KEYS)
        crank = Table(dict(self.crank), "crank")
        crank.read(CRANK_KEYS)
        crank.done()
        CrankSettings(**{**self.crank, "chunk_samples": self.chunk_samples})

    def with_windows(self, windows: Sequence[Sequence[float]] | None) -> PipelineConfig:
        """A copy with other event windows (``--window``).

        Parameters
        ----------
        windows : sequence of (float, float) or None
            Crank-angle windows ``(lo, hi)``, deg; ``None`` or empty: this configuration.

        Returns
        -------
        PipelineConfig
            The copy.
        """
        if not windows:
            return self
        ev = EventSettings(
            **{**self.events.__dict__, "windows": tuple(tuple(map(float, w)) for w in windows)}
        )
        return PipelineConfig(
            **{**{f.name: getattr(self, f.name) for f in fields(self)}, "events": ev}
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (the crank overrides as a dict).

        Returns
        -------
        dict
            Every section's fields.
        """
        d = asdict(self)
        d["crank"] = dict(self.crank)
        return d


_SECTIONS: dict[str, tuple[type, tuple[Key, ...]]] = {
    "highpass": (HighpassConfig, HIGHPASS_KEYS),
    "denoise": (DenoiseConfig, DENOISE_KEYS),
    "angle": (AngleConfig, ANGLE_KEYS),
    "stft": (StftConfig, STFT_KEYS),
    "events": (EventSettings, EVENT_KEYS),
    "clipping": (ClippingConfig, CLIPPING_KEYS),
}


def parse_config(text: str, path: Path | None = None) -> PipelineConfig:
    """Parse pipeline TOML.

    Parameters
    ----------
    text : str
        The configuration's TOML (``aetool/data/pipeline.toml`` documents every key).
    path : Path or None
        The file it came from, for the messages.

    Returns
    -------
    PipelineConfig
        The configuration, defaults for what is left out.

    Raises
    ------
    InputError
        One line naming the file, the table and key, the value and the expected range with unit.
    """
    where = str(path) if path else "pipeline config"
    doc = Document(text, where, ("pipeline", "crank", *_SECTIONS))
    doc.done()
    sections = {
        name: doc.table(name, {}).build(cls, _optional(keys))
        for name, (cls, keys) in _SECTIONS.items()
        if name in doc.data
    }
    crank = doc.table("crank", {})
    overrides = crank.read(CRANK_KEYS)
    crank.done()
    return doc.table("pipeline", {}).build(
        PipelineConfig, _optional(PIPELINE_KEYS), crank=overrides, **sections
    )


def load_config(path: str | Path | None) -> PipelineConfig:
    """The configuration in ``path``.

    Parameters
    ----------
    path : str, Path or None
        A pipeline TOML file; ``None``: the defaults.

    Returns
    -------
    PipelineConfig
        The configuration.

    Raises
    ------
    InputError
        The file cannot be read or a key is wrong (see :func:`parse_config`).
    """
    if path is None:
        return PipelineConfig()
    path = Path(path)
    return parse_config(read_text(path, "pipeline config"), path)


# ---------------------------------------------------------------------- clipping


@dataclass(frozen=True)
class ExtremeRuns:
    """Samples of a stretch of signal equal to its extreme value, as runs.

    The runs touching the stretch's two ends are kept apart (``lead``, ``trail``): joined
    with the next stretch's (:func:`join_runs`), a run crossing the boundary is judged
    against ``min_run`` whole, so the count does not depend on how the signal was cut.

    Attributes
    ----------
    value : float
        The extreme (largest or smallest) raw value; NaN when the stretch has no
        comparable sample (all NaN).
    n : int
        Samples of the stretch.
    lead, trail : int
        Lengths of the runs of ``value`` starting at the first and ending at the last sample
        (both ``n`` when every sample equals ``value``), samples.
    inner : int
        Samples in the runs of at least ``min_run`` that touch neither end.
    """

    value: float
    n: int
    lead: int = 0
    trail: int = 0
    inner: int = 0

    @property
    def full(self) -> bool:
        """Whether every sample of the stretch equals the extreme."""
        return self.n > 0 and self.lead == self.n

    def clipped(self, min_run: int) -> int:
        """Samples in runs of at least ``min_run``, the end runs included.

        Parameters
        ----------
        min_run : int
            Shortest run counted, samples.

        Returns
        -------
        int
            Clipped samples.
        """
        if self.value != self.value:  # NaN: nothing to count
            return 0
        if self.full:
            return self.n if self.n >= min_run else 0
        return self.inner + sum(r for r in (self.lead, self.trail) if r >= min_run)


def extreme_runs(raw: np.ndarray, largest: bool, min_run: int) -> ExtremeRuns:
    """The runs of a block's largest (or smallest) value.

    Parameters
    ----------
    raw : ndarray
        Raw float samples (NaN ignored).
    largest : bool
        The largest value rather than the smallest.
    min_run : int
        Shortest inner run counted, samples.

    Returns
    -------
    ExtremeRuns
        The extreme and its runs.
    """
    n = raw.size
    value = raw.max() if largest else raw.min()
    if value != value:  # NaN in the block: the extreme of the other samples
        ok = raw[~np.isnan(raw)]
        if ok.size == 0:
            return ExtremeRuns(float("nan"), n)
        value = ok.max() if largest else ok.min()
    padded = np.concatenate(([False], raw == value, [False]))
    edges = np.flatnonzero(np.diff(padded.view(np.int8)))
    starts, stops = edges[::2], edges[1::2]
    lengths = stops - starts
    lead = int(lengths[0]) if starts[0] == 0 else 0
    trail = int(lengths[-1]) if stops[-1] == n else 0
    inner = (starts > 0) & (stops < n) & (lengths >= min_run)
    return ExtremeRuns(float(value), n, lead, trail, int(lengths[inner].sum()))


def join_runs(a: ExtremeRuns | None, b: ExtremeRuns, largest: bool, min_run: int) -> ExtremeRuns:
    """The runs of two consecutive stretches joined (``a`` before ``b``).

    Parameters
    ----------
    a : ExtremeRuns or None
        The earlier stretch (``None``: nothing before ``b``).
    b : ExtremeRuns
        The stretch right after it.
    largest : bool
        Runs of the largest value rather than the smallest.
    min_run : int
        Shortest run counted, samples.

    Returns
    -------
    ExtremeRuns
        The runs of the joined stretch, at its extreme value.
    """
    if a is None:
        return b
    va, vb = a.value, b.value
    if vb != vb or (va == va and (va > vb if largest else va < vb)):
        b = ExtremeRuns(va, b.n)  # b holds none of a's extreme
    elif va != va or (vb > va if largest else vb < va):
        a = ExtremeRuns(vb, a.n)
    n = a.n + b.n
    if a.full and b.full:
        return ExtremeRuns(a.value, n, n, n)
    if a.full:
        return ExtremeRuns(a.value, n, a.n + b.lead, b.trail, b.inner)
    if b.full:
        return ExtremeRuns(a.value, n, a.lead, a.trail + b.n, a.inner)
    mid = a.trail + b.lead
    inner = a.inner + b.inner + (mid if mid >= min_run else 0)
    return ExtremeRuns(a.value, n, a.lead, b.trail, inner)


class ClipMeter:
    """Counts AE samples stuck at the channel's extremes (raw codes).

    Integer channels: samples at the dtype's limits (the ADC's full-scale codes). Float
    channels: samples in runs of at least ``min_run`` equal values at the largest or smallest
    value seen (a flat top); a run that continues from one block into the next counts as one
    run, so the count is the same however the signal is cut (in-process blocks, or the time
    blocks of a cluster run merged with :meth:`merge`).
    """

    def __init__(self, dtype: np.dtype, min_run: int = 3):
        self.dtype = np.dtype(dtype)
        self.min_run = int(min_run)
        self.n = 0
        self.count = 0
        self.hi: ExtremeRuns | None = None
        self.lo: ExtremeRuns | None = None

    def add(self, raw: np.ndarray) -> None:
        """Count the clipped samples of the next block of raw codes.

        Parameters
        ----------
        raw : ndarray
            Raw samples in the channel's stored dtype, following the blocks added before.
        """
        self.n += raw.size
        if raw.size == 0:
            return
        if self.dtype.kind in "iu":
            info = np.iinfo(self.dtype)
            self.count += int(np.count_nonzero((raw == info.max) | (raw == info.min)))
            return
        m = self.min_run
        self.hi = join_runs(self.hi, extreme_runs(raw, True, m), True, m)
        self.lo = join_runs(self.lo, extreme_runs(raw, False, m), False, m)

    def merge(self, later: ClipMeter) -> None:
        """Append the count of the samples right after these (a later time block's meter).

        Parameters
        ----------
        later : ClipMeter
            A meter of the same channel and ``min_run`` over the samples that follow.
        """
        self.n += later.n
        self.count += later.count
        m = self.min_run
        if later.hi is not None:
            self.hi = join_runs(self.hi, later.hi, True, m)
        if later.lo is not None:
            self.lo = join_runs(self.lo, later.lo, False, m)

    @property
    def fraction(self) -> float:
        """Fraction of the samples seen so far that are clipped (0–1)."""
        if self.dtype.kind in "iu":
            c = self.count
        else:
            c = sum(r.clipped(self.min_run) for r in (self.hi, self.lo) if r is not None)
        return c / self.n if self.n else 0.0


# ---------------------------------------------------------------------- result


@dataclass(frozen=True)
class ProcessResult:
    """What one pipeline run produced for one recording.

    ``ae`` and ``events`` are ``None`` for a recording without an AE channel (``skipped``
    says why); ``combustion`` holds the pressure analysis where there is a pressure channel.
    """

    recording_id: str
    crank: CrankAngle
    ae: CycleMatrix | None
    events: EventResult | None
    pressure: CycleMatrix | None
    speed: CycleMatrix
    stft: dict[str, Any] | None
    clipped_fraction: float
    warnings: tuple[str, ...]
    history: tuple[Mapping[str, Any], ...]
    config: PipelineConfig
    combustion: Any = None
    skipped: tuple[str, ...] = ()

    def summary(self) -> dict[str, Any]:
        """The ``process --json`` record of this recording.

        Returns
        -------
        dict
            JSON-able: id, mean speed (rpm), cycles, events, clipped fraction, warnings, ...
        """
        _, rpm_rev = self.crank.revolution_rpm()
        out = {
            "id": self.recording_id,
            "rpm_mean": self.crank.rpm_mean,
            "cycles": self.crank.n_cycles,
            "events": self.events.to_json() if self.events is not None else [],
            "clipped_fraction": self.clipped_fraction,
            "crank_source": self.crank.source,
            "crank_accuracy": self.crank.accuracy,
            "revolution_rpm": [float(x) for x in rpm_rev],
            "warnings": list(self.warnings),
        }
        if self.combustion is not None:
            out["combustion"] = self.combustion.summary()
        if self.skipped:
            out["skipped"] = list(self.skipped)
        return out

    def to_tree(self) -> dict[str, Any]:
        """The ``/recordings/<id>/processed`` group.

        Returns
        -------
        dict
            Arrays and attributes as :func:`aetool.store.write_tree` writes them.
        """
        tree: dict[str, Any] = {
            "crank": self.crank.to_tree(),
            "speed": self.speed.to_tree(),
            "clipped_fraction": self.clipped_fraction,
            "warnings": list(self.warnings),
            "history": list(self.history),
            "config": self.config.to_dict(),
            "summary": _json_tree(self.summary()),
        }
        t_rev, rpm_rev = self.crank.revolution_rpm()
        tree["speed_per_revolution"] = {"t_s": np.asarray(t_rev), "rpm": np.asarray(rpm_rev)}
        if self.ae is not None:
            tree["ae_rms"] = self.ae.to_tree()
        if self.events is not None:
            tree["events"] = self.events.to_tree()
        if self.combustion is not None:
            tree["combustion"] = self.combustion.to_tree()
        if self.pressure is not None:
            tree["pressure"] = self.pressure.to_tree()
        if self.stft is not None:
            st = self.stft
            tree["stft"] = {
                "angle_deg": st["angle_deg"],
                "freqs_hz": st["freqs_hz"],
                "mean_psd": st["mean_psd"].astype(np.float32),
                "segments_per_bin": st["segments_per_bin"],
                **{f"band_{i}": b.to_tree() for i, b in enumerate(st["bands"])},
                "nperseg": self.config.stft.nperseg,
                "hop": self.config.stft.hop,
                "window": self.config.stft.window,
            }
        return tree

    def plot(self, gain_dB: float | None = None) -> Any:
        """AE RMS ensemble around TDC with the detected events (amplitudes in dB_AE too when
        the AE preamplifier gain is given); without AE, the combustion analysis (or the crank
        speed).

        Parameters
        ----------
        gain_dB : float or None
            AE preamplifier gain, dB; ``None``: the one stored with the channel, if any.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        if self.events is not None and self.ae is not None:
            return self.events.plot(self.ae, gain_dB=gain_dB)
        if self.combustion is not None:
            return self.combustion.plot()
        return self.crank.plot()

    def to_dataframe(self) -> Any:
        """The crank-angle knots with the speed (see :meth:`CrankAngle.to_dataframe`).

        Returns
        -------
        pandas.DataFrame
            One row per knot.
        """
        if self.events is None:
            return self.crank.to_dataframe()
        return self.events.to_dataframe()

    def _repr_html_(self) -> str:
        head = (
            f"<b>Processed {html.escape(self.recording_id)}</b>: {self.crank.n_cycles} cycles, "
            f"{self.crank.rpm_mean:.1f} rpm, clipped {100 * self.clipped_fraction:.3g} %<br>"
        )
        if self.events is None:
            return head + html.escape("; ".join(self.skipped))
        from aetool.signal.events import events_html

        steps = " → ".join(html.escape(str(h.get("step", "?"))) for h in self.history)
        return (
            head
            + f"applied: {steps or 'nothing'}<br>"
            + events_html(self.events, None if self.ae is None else self.ae.attrs.get("gain_dB"))
        )


def _json_tree(d: Any) -> Any:
    """A summary with its ``None`` values dropped (HDF5 attributes hold no null)."""
    if isinstance(d, dict):
        return {k: _json_tree(v) for k, v in d.items() if v is not None}
    if isinstance(d, list):
        return [_json_tree(v) for v in d if v is not None]
    return d


# ---------------------------------------------------------------------- run


def _versions() -> dict[str, str]:
    import pywt
    import scipy

    return {"numpy": np.__version__, "scipy": scipy.__version__, "pywavelets": pywt.__version__}


def run(
    recording: Recording,
    config: PipelineConfig | None = None,
    progress: bool = True,
    windows: Sequence[Sequence[float]] | None = None,
) -> ProcessResult:
    """Run the pipeline on one recording (see the module notes).

    Parameters
    ----------
    recording
        The recording (lazy: channels stay on disk and are read block by block).
    config
        Pipeline configuration (defaults if ``None``).
    progress
        Show a progress bar on stderr.
    windows
        Event windows overriding the configuration's.

    Returns
    -------
    ProcessResult
        Crank angle, AE products (or why they were skipped), pressure, speed, combustion metrics, warnings and history.
    """
    cfg = (config or PipelineConfig()).with_windows(windows)
    versions = _versions()
    history: list[dict[str, Any]] = []
    warn: list[str] = []
    chunk = int(cfg.chunk_samples)
    if not cfg.channel and not recording.has_role("ae"):
        return _run_without_ae(recording, cfg, versions, history, warn, chunk)

    # the crank angle is decoded on a thread of its own while the AE blocks start through the
    # filters: only the binning and the STFT's angle axis need it
    pool = ThreadPoolExecutor(1, thread_name_prefix="aetool-crank") if _threaded(cfg) else None
    crank_args = {**cfg.crank, "chunk_samples": chunk}
    crank_future: Future[CrankAngle]
    if pool is not None:
        crank_future = pool.submit(crank_angle, recording, **crank_args)
    else:
        crank_future = Future()
        try:
            crank_future.set_result(crank_angle(recording, **crank_args))
        except Exception as exc:  # raised where the threaded run raises it: at .result()
            crank_future.set_exception(exc)
    try:
        return _run_with_crank(
            recording, cfg, crank_future, progress, versions, history, warn, chunk
        )
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _threaded(cfg: PipelineConfig) -> bool:
    """Whether the stages run on threads of their own: asked for, and a core free for them
    (not in a local cluster's worker, nor where this process may use one core)."""
    return cfg.threads and usable_cores() > 1


def _mask_gaps(
    binner: EnergyBinner,
    gaps: list[tuple[int, int]],
    ae: Channel,
    cfg: PipelineConfig,
    fs: float,
    dn_settings: Any,
    warn: list[str],
) -> None:
    """Leave the bins of non-finite AE runs out of the angle-domain products, widened by how
    far the high-pass and the wavelet transform carry a sample, and say so."""
    reach = 0
    if cfg.highpass.enabled:
        reach += lookahead_samples(design_highpass(cfg.highpass.cutoff_hz, fs, cfg.highpass.order))
    if cfg.denoise.enabled:
        reach += block_margin(dn_settings.wavelet, dn_settings.level)
    masked = sum(binner.mask_samples(a - reach, b + reach) for a, b in gaps)
    missing = sum(b - a for a, b in gaps)
    msg = (
        f"AE channel {ae.name!r}: {missing} non-finite samples in {len(gaps)} run(s) "
        f"({1e3 * missing / fs:.3g} ms) left out of the angle-domain products: {masked} "
        f"cycle×angle bins masked"
    )
    warn.append(msg)
    warnings.warn(msg, stacklevel=3)


@dataclass(frozen=True)
class Span:
    """The sample ranges one pass of the AE path covers (the whole recording, or a time block).

    Attributes
    ----------
    core : (int, int)
        Samples whose products the pass returns: the angle bins' sums, the clipping and the
        non-finite runs.
    out : (int, int)
        Samples the last stages give: ``core`` and what the STFT segments centred in it need.
    denoise : (int, int)
        Samples the high-pass gives: ``out`` and the denoising windows' margins.
    read : (int, int)
        Samples read: ``denoise``, the forward filter's warm-up before it and the backward
        pass's lookahead after it.
    stft : (int, int, int) or None
        Segments ``p0 … p1 − 1`` the pass computes (those centred in ``core``; the first and
        last blocks take the zero-padded ones at the ends) and the sample the STFT's input
        starts at (on the hop grid); ``None``: the whole-signal transform.
    """

    core: tuple[int, int]
    out: tuple[int, int]
    denoise: tuple[int, int]
    read: tuple[int, int]
    stft: tuple[int, int, int] | None = None

    @classmethod
    def whole(cls, n: int) -> Span:
        """The span of a one-pass run over all ``n`` samples.

        Parameters
        ----------
        n : int
            Samples of the AE channel.

        Returns
        -------
        Span
            Every range ``(0, n)``.
        """
        return cls((0, n), (0, n), (0, n), (0, n))


@dataclass
class AeProducts:
    """What one pass of the AE path accumulated over its span's core.

    Attributes
    ----------
    binner : EnergyBinner
        Sums of x² and counts per (cycle, angle bin).
    spectrum : AngleSpectrum or None
        STFT sums per angle bin (``None``: STFT disabled).
    clip : ClipMeter
        The clipped samples.
    gaps : list of (int, int)
        Runs of non-finite samples ``(start, stop)``, channel sample indices.
    """

    binner: EnergyBinner
    spectrum: AngleSpectrum | None
    clip: ClipMeter
    gaps: list[tuple[int, int]]


def ae_channel(recording: Recording, cfg: PipelineConfig) -> Channel:
    """The AE channel the pipeline processes.

    Parameters
    ----------
    recording : Recording
        The recording.
    cfg : PipelineConfig
        Its ``channel`` names it; empty: the recording's ``ae`` role.

    Returns
    -------
    Channel
        The channel.
    """
    return recording[cfg.channel] if cfg.channel else recording.channel("ae")


def ae_pass(
    ae: Channel,
    cfg: PipelineConfig,
    span: Span,
    crank: Any,
    update: Any = None,
) -> AeProducts:
    """The AE path over a span: read, clipping, high-pass, denoising, angle bins and STFT.

    The one stage code of the in-process run (the whole span) and of a time block of a
    cluster run: the blocks, windows and backward passes lie on the whole signal's grids, so
    a time block's products are the whole run's over its core.

    Parameters
    ----------
    ae : Channel
        The AE channel.
    cfg : PipelineConfig
        The settings.
    span : Span
        The sample ranges to cover.
    crank : callable
        Returns the :class:`CrankAngle` (called once the filter threads have started, so a
        decoding on another thread overlaps them).
    update : callable or None
        Called with the samples of each block consumed (a progress bar's ``update``).

    Returns
    -------
    AeProducts
        The accumulated products of ``span.core``.
    """
    chunk = int(cfg.chunk_samples)
    n = ae.n_samples
    fs = ae.fs_hz
    clip = ClipMeter(ae.raw_dtype, cfg.clipping.min_run)
    dn_settings = cfg.denoise.settings()
    b0, b1 = span.core
    r0, r1 = span.read
    gaps: list[tuple[int, int]] = []  # runs of non-finite AE samples (start, stop)

    def source() -> Any:
        s = r0
        while s < r1:
            e = min(r1, (s // chunk + 1) * chunk)  # on the whole run's chunk grid
            raw = ae.raw(s, e)
            c0, c1 = max(b0, s), min(b1, e)
            if c1 > c0:
                clip.add(raw if (c0, c1) == (s, e) else raw[c0 - s : c1 - s])
            x = np.multiply(raw, ae.scale, dtype=np.float64)  # widen and scale in one pass
            if ae.offset != 0.0:
                x += ae.offset
            if x.dtype.kind == "f" and not np.isfinite(x).all():
                # a dropout (NaN run) would spread through the recursive filter into every
                # later sample: zero it for the filters, remember it, mask its bins after
                bad = ~np.isfinite(x)
                edges = np.flatnonzero(np.diff(np.concatenate(([0], bad.view(np.int8), [0]))))
                for ga, gb in zip(edges[::2] + s, edges[1::2] + s, strict=True):
                    ga, gb = max(int(ga), b0), min(int(gb), b1)
                    if gb <= ga:
                        continue
                    if gaps and gaps[-1][1] == ga:
                        gaps[-1] = (gaps[-1][0], gb)
                    else:
                        gaps.append((ga, gb))
                x[bad] = 0.0
            yield s, x
            s = e

    stream = source()
    if cfg.highpass.enabled:
        stream = highpass_blocks(
            stream,
            n,
            fs,
            cfg.highpass.cutoff_hz,
            cfg.highpass.order,
            cfg.highpass.zero_phase,
            core=chunk,
            first=r0,
            emit=span.denoise,
        )
    if cfg.dtype == "float32":
        # after the recursive filter (kept in float64), the wavelet transform and the STFT run in
        # float32: its 24-bit mantissa is finer than a 16-bit ADC's steps, and halves their cost
        stream = ((s, b.astype(np.float32)) for s, b in stream)
    stage_threads = _threaded(cfg)
    if stage_threads:
        stream = threaded(stream)
    if cfg.denoise.enabled:
        stream = denoise_blocks(
            stream, n, dn_settings, core=chunk, first=span.denoise[0], emit=span.out
        )
        if stage_threads:
            stream = threaded(stream)
    first = next(stream, None)  # starts the filter threads; they run ahead while the crank decodes
    try:
        ca = crank()
    except BaseException:
        stream.close()
        raise
    if first is not None:
        stream = itertools.chain([first], stream)
    whole = span.core == (0, n) and span.out == (0, n)
    cycles = None
    if not whole:  # a time block: the cycles from its first sample to its last one given
        t = ae.t0_s + np.array([b0, max(b0, span.out[1] - 1)]) / fs
        th = ca.angle_at(np.clip(t, ca.t_start_s, ca.t_stop_s))
        cycles = (math.floor(float(th[0]) / 720.0), math.floor(float(th[1]) / 720.0) + 1)
    binner = EnergyBinner(ca, fs, ae.t0_s, cfg.angle.bin_deg, cycles)
    stft_stream = spectrum = None
    s0 = span.out[0]
    if cfg.stft.enabled:
        sft = make_stft(fs, cfg.stft.nperseg, cfg.stft.hop, cfg.stft.window)
        spectrum = AngleSpectrum(ca, sft, ae.t0_s, cfg.stft.bin_deg, cfg.stft.bands_hz, cycles)
        if span.stft is None:
            stft_stream = StftStream(sft, n)
        else:
            p0, p1, s0 = span.stft
            stft_stream = StftStream(sft, n, (p0, p1), s0) if p1 > p0 else None
    for start, block in stream:
        end = start + block.size
        if whole or (start >= b0 and end <= b1):
            binner.add(start, block)
        elif end > b0 and start < b1:
            a, b = max(b0, start), min(b1, end)
            binner.add(a, block[a - start : b - start])
        if stft_stream is not None and spectrum is not None and end > s0:
            p, power = stft_stream.add(block if start >= s0 else block[s0 - start :])
            if p.size:
                spectrum.add(p, power)
        if update is not None:
            update(block.size)
    if stft_stream is not None and spectrum is not None:
        p, power = stft_stream.finish()
        if p.size:
            spectrum.add(p, power)
    return AeProducts(binner, spectrum, clip, gaps)


def crank_entry(
    ca: CrankAngle, versions: dict[str, str], history: list[dict[str, Any]], warn: list[str]
) -> None:
    """Record the crank-angle step in the history and re-issue its warnings.

    Parameters
    ----------
    ca : CrankAngle
        The decoded crank angle.
    versions : dict
        Library versions for the history entry.
    history : list of dict
        The run's history, appended to.
    warn : list of str
        The run's warnings, appended to.
    """
    history.append(history_entry("crank_angle", {**ca.settings, "source": ca.source, **versions}))
    warn.extend(ca.diagnostics.get("warnings", []))
    for w in ca.diagnostics.get("warnings", []):
        warnings.warn(w, stacklevel=3)


def _run_with_crank(
    recording: Recording,
    cfg: PipelineConfig,
    crank_future: Future,
    progress: bool,
    versions: dict[str, str],
    history: list[dict[str, Any]],
    warn: list[str],
    chunk: int,
) -> ProcessResult:
    ae = ae_channel(recording, cfg)
    n = ae.n_samples
    got: list[CrankAngle] = []

    def crank() -> CrankAngle:
        ca = crank_future.result()
        crank_entry(ca, versions, history, warn)
        got.append(ca)
        return ca

    with progress_bar(
        total=n, desc=f"process {recording.id}", unit="S", unit_scale=True, enabled=progress
    ) as bar:
        products = ae_pass(ae, cfg, Span.whole(n), crank, bar.update)
    return finish_run(recording, cfg, got[0], products, versions, history, warn)


def finish_run(
    recording: Recording,
    cfg: PipelineConfig,
    ca: CrankAngle,
    products: AeProducts,
    versions: dict[str, str],
    history: list[dict[str, Any]],
    warn: list[str],
) -> ProcessResult:
    """From the AE path's products to the result: masked gaps, RMS, STFT products, events,
    the clipping warning, pressure, speed and combustion, and their history.

    Parameters
    ----------
    recording : Recording
        The recording (its pressure channel is read here).
    cfg : PipelineConfig
        The settings.
    ca : CrankAngle
        The crank angle (its history entry already in ``history``).
    products : AeProducts
        The AE path's products over the whole recording (one pass, or merged time blocks).
    versions : dict
        Library versions for the history entries.
    history : list of dict
        The run's history so far, appended to.
    warn : list of str
        The run's warnings so far, appended to.

    Returns
    -------
    ProcessResult
        The run's result.
    """
    ae = ae_channel(recording, cfg)
    fs = ae.fs_hz
    chunk = int(cfg.chunk_samples)
    dn_settings = cfg.denoise.settings()
    binner, spectrum, clip, gaps = products.binner, products.spectrum, products.clip, products.gaps
    if cfg.highpass.enabled:
        sos = design_highpass(cfg.highpass.cutoff_hz, fs, cfg.highpass.order)
        history.append(
            history_entry(
                "highpass",
                {
                    **asdict(cfg.highpass),
                    "channel": ae.name,
                    "lookahead_samples": lookahead_samples(sos),
                    **versions,
                },
            )
        )
    if cfg.denoise.enabled:
        history.append(
            history_entry(
                "denoise",
                {
                    **asdict(cfg.denoise),
                    "channel": ae.name,
                    "block_margin": block_margin(cfg.denoise.wavelet, cfg.denoise.level),
                    "chunk_samples": chunk,
                    **versions,
                },
            )
        )
    if gaps:
        _mask_gaps(binner, gaps, ae, cfg, fs, dn_settings, warn)
    matrix = binner.result(quantity=f"AE RMS ({ae.name})", unit=ae.unit)
    history.append(
        history_entry(
            "angle_bins",
            {"bin_deg": cfg.angle.bin_deg, "channel": ae.name, "statistic": "rms", **versions},
        )
    )
    stft_products = None
    if spectrum is not None:
        stft_products = spectrum.result(unit=ae.unit)
        history.append(
            history_entry("stft", {**asdict(cfg.stft), "scaling": "psd onesided2X", **versions})
        )
    events = detect_events(matrix, cfg.events)
    history.append(history_entry("events", {**asdict(cfg.events), **versions}))

    frac = clip.fraction
    if frac > cfg.clipping.warn_fraction:
        msg = f"AE channel {ae.name!r} clipped: {100 * frac:.4g} % of samples at full scale"
        warn.append(msg)
        warnings.warn(msg, stacklevel=2)
    pressure, speed, combustion = _angle_channels(recording, ca, cfg, chunk, history, warn)
    return ProcessResult(
        recording.id,
        ca,
        matrix,
        events,
        pressure,
        speed,
        stft_products,
        frac,
        tuple(warn),
        tuple(history),
        cfg,
        combustion,
    )


# ---------------------------------------------------------------------- without AE, combustion


def _run_without_ae(
    recording: Recording,
    cfg: PipelineConfig,
    versions: dict[str, str],
    history: list[dict[str, Any]],
    warn: list[str],
    chunk: int,
) -> ProcessResult:
    """Encoder (+ pressure) recordings: crank angle, speed, pressure per cycle and the
    combustion analysis; the AE products are skipped with one line saying why."""
    have = ", ".join(f"{c.name} ({c.role})" for c in recording.channels.values())
    skipped = (
        f"AE products (RMS per crank angle, STFT, events) skipped: recording {recording.id!r} "
        f"has no 'ae' channel ({have})",
    )
    ca = crank_angle(recording, **{**cfg.crank, "chunk_samples": chunk})
    history.append(history_entry("crank_angle", {**ca.settings, "source": ca.source, **versions}))
    warn.extend(ca.diagnostics.get("warnings", []))
    for w in ca.diagnostics.get("warnings", []):
        warnings.warn(w, stacklevel=2)
    pressure, speed, combustion = _angle_channels(recording, ca, cfg, chunk, history, warn)
    return ProcessResult(
        recording.id,
        ca,
        None,
        None,
        pressure,
        speed,
        None,
        0.0,
        tuple(warn),
        tuple(history),
        cfg,
        combustion,
        skipped,
    )


def _angle_channels(
    recording: Recording,
    ca: CrankAngle,
    cfg: PipelineConfig,
    chunk: int,
    history: list[dict[str, Any]],
    warn: list[str],
) -> tuple[CycleMatrix | None, Any, Any]:
    """The pressure (if any) and the speed on the crank-angle grid, and the combustion
    analysis of the pressure."""
    pressure = None
    if recording.has_role("pressure"):
        pressure = angle_grid(recording.channel("pressure"), ca, cfg.angle.channel_bin_deg, chunk)
        history.append(
            history_entry(
                "resample_pressure",
                {
                    "bin_deg": cfg.angle.channel_bin_deg,
                    "antialias_taps": pressure.attrs["antialias_taps"],
                },
            )
        )
    speed = speed_matrix(ca, cfg.angle.channel_bin_deg)
    return pressure, speed, _combustion(recording, pressure, history, warn)


def _combustion(
    recording: Recording,
    pressure: CycleMatrix | None,
    history: list[dict[str, Any]],
    warn: list[str],
) -> Any:
    """Combustion metrics of the pressure per cycle; a pressure that cannot be analysed (a
    voltage without a scale, no compression peak) is a warning, not a failed run."""
    if pressure is None or pressure.n_cycles == 0:
        return None
    from aetool.engine.combustion import CombustionSettings, EngineGeometry, analyse_cycles

    name = recording.channel("pressure").name
    engine_table = (
        dict(recording.attrs.get("engine", {}) or {})
        if isinstance(recording.attrs, Mapping)
        else {}
    )
    try:
        geometry = EngineGeometry.from_table(engine_table)
        settings = CombustionSettings()
        result = analyse_cycles(
            pressure.angle_deg,
            pressure.values,
            pressure.unit,
            pressure.cycles,
            geometry,
            settings,
            name,
        )
    except InputError as exc:
        msg = f"combustion metrics skipped: {exc}"
        warn.append(msg)
        warnings.warn(msg, stacklevel=3)
        return None
    warn.extend(result.warnings)
    for w in result.warnings:
        warnings.warn(w, stacklevel=3)
    history.append(
        history_entry(
            "combustion", {**asdict(settings), **asdict(geometry), "model": result.method}
        )
    )
    return result


def process_store(
    store_path: str | Path,
    rec_ids: Sequence[str] | None = None,
    config: PipelineConfig | None = None,
    progress: bool = True,
    windows: Sequence[Sequence[float]] | None = None,
    wait_s: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    retries: int = 2,
    block_s: float | None = DEFAULT_BLOCK_S,
) -> list[ProcessResult]:
    """Run the pipeline on recordings of a store and write ``/recordings/<id>/processed``.

    All recordings are processed first (reading the store, without its writer lock: an ingest
    need not wait for a long processing run), then written in one atomic transaction: a
    failure on any recording leaves the store as it was. Under the lock each recording's
    generation is compared with the one that was read: a recording ingested again (or
    removed) meanwhile is a :class:`StoreError` and nothing is written (the products would
    belong to data the store no longer holds). Warnings raised while processing are collected
    into each result's ``warnings`` and re-issued. ``wait_s`` bounds the wait for another
    writer's lock (default :data:`aetool.store.DEFAULT_WAIT_S`).

    Parameters
    ----------
    store_path : str or Path
        The store.
    rec_ids : sequence of str or None
        Recordings to process; ``None``: all.
    config : PipelineConfig or None
        Configuration (defaults if ``None``).
    progress : bool
        Show progress bars on stderr.
    windows : sequence of (float, float) or None
        Event windows overriding the configuration's, deg.
    wait_s : float or None
        Longest wait for another writer's lock, s.
    workers : int or None
        ``N > 1``: each recording processed by a task on a local cluster of N single-threaded
        worker processes (:func:`aetool.campaign.cluster.client_for`); ``None`` or 1: in this
        process. The workers only read the store; this process writes the products.
    scheduler : str or None
        Address of an existing dask.distributed scheduler to process the recordings on (the
        store must be on a file system its workers share).
    client : distributed.Client or None
        An already connected client to use instead of ``workers`` / ``scheduler``.
    retries : int
        Times the scheduler retries a recording whose task raised.
    block_s : float or None
        On a cluster, a recording whose AE channel is longer than this [s] is processed in
        time blocks of about this length, one task each (:mod:`aetool.signal.blocks`), with
        the one-task result; ``None``: one task per recording. Not used in this process.

    Returns
    -------
    list of ProcessResult
        One per recording, in order.
    """
    from aetool.names import check_name
    from aetool.store import (
        DEFAULT_WAIT_S,
        open_store,
        transaction,
        tree_nbytes,
    )

    cfg = (config or PipelineConfig()).with_windows(windows)
    results: list[ProcessResult] = []
    read_generation: dict[str, int] = {}
    batch = client is not None or scheduler is not None or (workers is not None and workers > 1)
    if block_s is not None and not (math.isfinite(block_s) and block_s > 0):
        raise InputError(f"--block-s {block_s!r}: expected a block length > 0 s")
    staging = contextlib.ExitStack()  # a batch's tasks write their products beside the store
    if batch:
        from aetool.campaign.batch import batch_client, process_batch, product_staging
        from aetool.campaign.cluster import check_request

        if client is None:
            check_request(workers, scheduler)
        with open_store(store_path) as store:
            ids = list(rec_ids) if rec_ids else store.ids
            for rec_id in ids:
                check_name(rec_id, "--id")
                store.generation(rec_id)  # an unknown id: refused before a cluster starts
        folder = staging.enter_context(product_staging(store_path))
        with staging, batch_client(client, workers, scheduler) as c:
            results, read_generation, trees = process_batch(
                store_path, ids, cfg, c, retries, progress, staging=folder, block_s=block_s
            )
            staging = staging.pop_all()  # kept until the products are committed
    else:
        with open_store(store_path) as store:
            for rec_id in list(rec_ids) if rec_ids else store.ids:
                check_name(rec_id, "--id")
                read_generation[rec_id] = store.generation(rec_id)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    result = run(store.recording(rec_id), cfg, progress=progress)
                for w in caught:
                    warnings.warn(f"{rec_id}: {w.message}", stacklevel=2)
                results.append(result)
        trees = [result.to_tree() for result in results]
    need = sum(tree_nbytes(tree) for tree in trees)  # space reserved before anything is written
    with (
        staging,
        transaction(
            store_path, DEFAULT_WAIT_S if wait_s is None else wait_s, need_bytes=need
        ) as writer,
    ):
        for result in results:
            rec_id = result.recording_id
            generation = writer.generation(rec_id)
            if generation != read_generation[rec_id]:
                raise StoreError(
                    f"{store_path}: recording {rec_id!r} was {'removed' if generation is None else 'ingested again'} "
                    "while it was processed; nothing written (run process again)"
                )
        for result, tree in zip(results, trees):
            writer.write_processed(result.recording_id, tree)
    return results
