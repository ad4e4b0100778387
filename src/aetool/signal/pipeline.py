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

A recording without an AE channel (encoder + pressure, as many test benches record) gets the
crank angle, the speed per revolution, the pressure per cycle and the combustion analysis; the
AE products are skipped with one line saying why (``ProcessResult.skipped``).

Every step appends ``{"step", "parameters", "aetool_version"}`` (with the library versions in
``parameters``) to the result's history, after it has succeeded.

The configuration file's every key and default is documented in
``acquisition_formats/pipeline.toml``.
"""

from __future__ import annotations

import html
import itertools
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from aetool.errors import InputError, StoreError
from aetool.progress import progress as progress_bar
from aetool.provenance import history_entry
from aetool.recording import Channel, Recording
from aetool.signal._stream import threaded
from aetool.signal.angle import CycleMatrix, EnergyBinner, bins_per_cycle, speed_matrix
from aetool.signal.crank import CrankAngle, CrankSettings, crank_angle
from aetool.signal.denoise import DenoiseSettings, block_margin, denoise_blocks
from aetool.signal.events import EventResult, EventSettings, detect_events
from aetool.signal.filters import design_highpass, highpass_blocks, lookahead_samples
from aetool.signal.resample import angle_grid
from aetool.signal.spectral import AngleSpectrum, StftStream, make_stft

DEFAULT_CHUNK = 1 << 20


def _bad(section: str, key: str, value: Any, why: str) -> InputError:
    return InputError(f"pipeline [{section}] {key} = {value!r}: {why}")


@dataclass(frozen=True)
class HighpassConfig:
    """``[highpass]``: Butterworth high-pass (see :mod:`aetool.signal.filters`)."""

    enabled: bool = True
    cutoff_hz: float = 100e3
    order: int = 4
    zero_phase: bool = True

    def __post_init__(self) -> None:
        if not self.cutoff_hz > 0:
            raise _bad("highpass", "cutoff_hz", self.cutoff_hz, "expected > 0 Hz")
        if not 1 <= self.order <= 16:
            raise _bad("highpass", "order", self.order, "expected an integer 1–16")


@dataclass(frozen=True)
class DenoiseConfig:
    """``[denoise]``: wavelet shrinkage (see :mod:`aetool.signal.denoise`)."""

    enabled: bool = True
    wavelet: str = "sym4"
    level: int = 5
    method: str = "BayesShrink"
    mode: str = "soft"
    sigma_mode: str = "level"

    def __post_init__(self) -> None:
        try:
            self.settings()
        except InputError as exc:
            raise InputError(f"pipeline [denoise] {str(exc).removeprefix('denoise ')}") from None

    def settings(self) -> DenoiseSettings:
        return DenoiseSettings(wavelet=self.wavelet, level=self.level, method=self.method, mode=self.mode,
                               sigma_mode=self.sigma_mode)


@dataclass(frozen=True)
class AngleConfig:
    """``[angle]``: crank-angle grids."""

    bin_deg: float = 0.1
    channel_bin_deg: float = 1.0

    def __post_init__(self) -> None:
        for key in ("bin_deg", "channel_bin_deg"):
            value = getattr(self, key)
            try:
                bins_per_cycle(value)
            except InputError:
                raise _bad("angle", key, value, "expected > 0 deg dividing 720° into whole bins") from None


@dataclass(frozen=True)
class StftConfig:
    """``[stft]``: spectrogram settings."""

    enabled: bool = True
    nperseg: int = 1024
    hop: int = 1024
    window: str = "hann"
    bin_deg: float = 5.0
    bands_hz: tuple[tuple[float, float], ...] = ((100e3, 300e3), (300e3, 500e3))

    def __post_init__(self) -> None:
        if self.nperseg < 8:
            raise _bad("stft", "nperseg", self.nperseg, "expected ≥ 8 samples")
        if not 1 <= self.hop <= self.nperseg:
            raise _bad("stft", "hop", self.hop, f"expected 1 ≤ hop ≤ nperseg = {self.nperseg} samples")
        try:
            bins_per_cycle(self.bin_deg)
        except InputError:
            raise _bad("stft", "bin_deg", self.bin_deg, "expected > 0 deg dividing 720°") from None
        bands = tuple((float(b[0]), float(b[1])) for b in self.bands_hz)
        for lo, hi in bands:
            if not 0 <= lo < hi:
                raise _bad("stft", "bands_hz", [lo, hi], "expected [lo, hi] Hz with 0 ≤ lo < hi")
        object.__setattr__(self, "bands_hz", bands)


@dataclass(frozen=True)
class ClippingConfig:
    """``[clipping]``: detection of a saturated AE channel."""

    min_run: int = 3
    warn_fraction: float = 0.0

    def __post_init__(self) -> None:
        if self.min_run < 1:
            raise _bad("clipping", "min_run", self.min_run, "expected ≥ 1 sample")
        if not 0 <= self.warn_fraction < 1:
            raise _bad("clipping", "warn_fraction", self.warn_fraction, "expected 0 ≤ fraction < 1")


@dataclass(frozen=True)
class PipelineConfig:
    """The whole pipeline configuration (``acquisition_formats/pipeline.toml``)."""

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
        if not 4096 <= int(self.chunk_samples) <= 1 << 30:
            raise _bad("pipeline", "chunk_samples", self.chunk_samples, "expected 4096–2**30 samples")
        if self.dtype not in ("float32", "float64"):
            raise _bad("pipeline", "dtype", self.dtype, "expected 'float32' or 'float64'")
        known = set(CrankSettings.__dataclass_fields__) - {"chunk_samples"}
        extra = sorted(set(self.crank) - known)
        if extra:
            raise InputError(f"pipeline [crank]: unknown key {extra[0]!r} (expected one of {sorted(known)})")
        try:
            CrankSettings(**{**self.crank, "chunk_samples": self.chunk_samples})
        except InputError as exc:
            raise InputError(f"pipeline [crank] {str(exc).removeprefix('crank ')}") from None
        except TypeError as exc:
            raise InputError(f"pipeline [crank]: {exc}") from None

    def with_windows(self, windows: Sequence[Sequence[float]] | None) -> PipelineConfig:
        """A copy with other event windows (``--window``)."""
        if not windows:
            return self
        ev = EventSettings(**{**self.events.__dict__, "windows": tuple(tuple(map(float, w)) for w in windows)})
        return PipelineConfig(**{**{f.name: getattr(self, f.name) for f in fields(self)}, "events": ev})

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["crank"] = dict(self.crank)
        return d


_SECTIONS = {"highpass": HighpassConfig, "denoise": DenoiseConfig, "angle": AngleConfig, "stft": StftConfig,
             "events": EventSettings, "clipping": ClippingConfig}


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


def _check_bounds(name: str, values: Mapping[str, Any]) -> None:
    for key, value in values.items():
        bound = BOUNDS.get((name, key))
        if bound is None or isinstance(value, bool) or not isinstance(value, int | float):
            continue
        lo, hi, unit = bound
        if not lo <= value <= hi:
            raise _bad(name, key, value, f"expected {lo:g}–{hi:g} {unit}")


def _section(name: str, cls: type, table: Any) -> Any:
    if not isinstance(table, Mapping):
        raise InputError(f"pipeline [{name}]: expected a table")
    known = {f.name for f in fields(cls)}
    extra = sorted(set(table) - known)
    if extra:
        raise InputError(f"pipeline [{name}]: unknown key {extra[0]!r} (expected one of {sorted(known)})")
    values = dict(table)
    for f in fields(cls):
        if f.name in values:
            v = values[f.name]
            default = getattr(cls(), f.name) if f.name != "windows" else None
            if isinstance(default, bool) and not isinstance(v, bool):
                raise _bad(name, f.name, v, "expected true or false")
            if isinstance(default, int | float) and not isinstance(default, bool) and (
                    isinstance(v, bool) or not isinstance(v, int | float)):
                raise _bad(name, f.name, v, "expected a number")
            if isinstance(default, int) and not isinstance(default, bool) and isinstance(v, float):
                if not v.is_integer():
                    raise _bad(name, f.name, v, "expected an integer")
                values[f.name] = int(v)
            if isinstance(default, str) and not isinstance(v, str):
                raise _bad(name, f.name, v, "expected a string")
            if f.name in ("windows", "bands_hz"):
                if not isinstance(v, list) or not all(isinstance(w, list) and len(w) == 2 for w in v):
                    raise _bad(name, f.name, v, "expected a list of [lo, hi] pairs")
                values[f.name] = tuple(tuple(float(x) for x in w) for w in v)
    try:
        section = cls(**values)
    except InputError as exc:
        msg = str(exc)
        if msg.startswith("pipeline"):
            raise
        raise InputError(f"pipeline [{name}] {msg.split(' ', 1)[1] if msg.startswith(name) else msg}") from None
    except (OverflowError, ValueError, ZeroDivisionError) as exc:  # a value beyond what the checks can compute
        _check_bounds(name, values)
        raise InputError(f"pipeline [{name}]: {exc}") from None
    _check_bounds(name, values)  # after the section's own checks, which word their own messages
    return section


def parse_config(text: str, path: Path | None = None) -> PipelineConfig:
    """Parse pipeline TOML; :class:`InputError` names the file, key, value and unit."""
    where = str(path) if path else "pipeline config"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML ({exc})") from None
    try:
        known = {"pipeline", "crank", *_SECTIONS}
        extra = sorted(set(data) - known)
        if extra:
            raise InputError(f"pipeline: unknown table [{extra[0]}] (expected {sorted(known)})")
        top = data.get("pipeline", {})
        unknown = sorted(set(top) - {"chunk_samples", "channel", "dtype", "threads"})
        if unknown:
            raise InputError(
                f"pipeline [pipeline]: unknown key {unknown[0]!r} (expected chunk_samples, channel, dtype, threads)")
        threads = top.get("threads", True)
        if not isinstance(threads, bool):
            raise _bad("pipeline", "threads", threads, "expected true or false")
        chunk = top.get("chunk_samples", DEFAULT_CHUNK)
        if isinstance(chunk, bool) or not isinstance(chunk, int):
            raise _bad("pipeline", "chunk_samples", chunk, "expected an integer number of samples")
        channel = top.get("channel", "")
        if not isinstance(channel, str):
            raise _bad("pipeline", "channel", channel, "expected a channel name")
        kwargs = {name: _section(name, cls, data[name]) for name, cls in _SECTIONS.items() if name in data}
        dtype = top.get("dtype", "float32")
        return PipelineConfig(chunk_samples=chunk, channel=channel, dtype=dtype, threads=threads,
                              crank=dict(data.get("crank", {})), **kwargs)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def load_config(path: str | Path | None) -> PipelineConfig:
    """The configuration in ``path`` (defaults for ``None``)."""
    if path is None:
        return PipelineConfig()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read pipeline config ({exc.strerror})") from None
    return parse_config(text, path)


# ---------------------------------------------------------------------- clipping


class ClipMeter:
    """Counts AE samples stuck at the channel's extremes (raw codes).

    Integer channels: samples at the dtype's limits (the ADC's full-scale codes). Float
    channels: samples in runs of at least ``min_run`` equal values at the largest or smallest
    value seen (a flat top).
    """

    def __init__(self, dtype: np.dtype, min_run: int = 3):
        self.dtype = np.dtype(dtype)
        self.min_run = int(min_run)
        self.n = 0
        self.count = 0
        self.hi = -np.inf
        self.lo = np.inf
        self.hi_count = 0
        self.lo_count = 0

    def add(self, raw: np.ndarray) -> None:
        self.n += raw.size
        if raw.size == 0:
            return
        if self.dtype.kind in "iu":
            info = np.iinfo(self.dtype)
            self.count += int(np.count_nonzero((raw == info.max) | (raw == info.min)))
            return
        for attr in ("hi", "lo"):
            value = raw.max() if attr == "hi" else raw.min()
            runs = _run_samples(raw == value, self.min_run)
            current = getattr(self, attr)
            better = value > current if attr == "hi" else value < current
            if better:
                setattr(self, attr, value)
                setattr(self, f"{attr}_count", runs)
            elif value == current:
                setattr(self, f"{attr}_count", getattr(self, f"{attr}_count") + runs)

    @property
    def fraction(self) -> float:
        c = self.count if self.dtype.kind in "iu" else self.hi_count + self.lo_count
        return c / self.n if self.n else 0.0


def _run_samples(mask: np.ndarray, min_run: int) -> int:
    if min_run <= 1:
        return int(mask.sum())
    padded = np.concatenate(([False], mask, [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    lengths = edges[1::2] - edges[::2]
    return int(lengths[lengths >= min_run].sum())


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
        """The ``process --json`` record of this recording."""
        _, rpm_rev = self.crank.revolution_rpm()
        out = {"id": self.recording_id, "rpm_mean": self.crank.rpm_mean, "cycles": self.crank.n_cycles,
               "events": self.events.to_json() if self.events is not None else [],
               "clipped_fraction": self.clipped_fraction,
               "crank_source": self.crank.source, "crank_accuracy": self.crank.accuracy,
               "revolution_rpm": [float(x) for x in rpm_rev],
               "warnings": list(self.warnings)}
        if self.combustion is not None:
            out["combustion"] = self.combustion.summary()
        if self.skipped:
            out["skipped"] = list(self.skipped)
        return out

    def to_tree(self) -> dict[str, Any]:
        """The ``/recordings/<id>/processed`` group."""
        tree: dict[str, Any] = {
            "crank": self.crank.to_tree(), "speed": self.speed.to_tree(), "clipped_fraction": self.clipped_fraction,
            "warnings": list(self.warnings), "history": list(self.history), "config": self.config.to_dict(),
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
                "angle_deg": st["angle_deg"], "freqs_hz": st["freqs_hz"],
                "mean_psd": st["mean_psd"].astype(np.float32), "segments_per_bin": st["segments_per_bin"],
                **{f"band_{i}": b.to_tree() for i, b in enumerate(st["bands"])},
                "nperseg": self.config.stft.nperseg, "hop": self.config.stft.hop, "window": self.config.stft.window,
            }
        return tree

    def plot(self, gain_dB: float | None = None) -> Any:
        """AE RMS ensemble around TDC with the detected events (amplitudes in dB_AE too when
        the AE preamplifier gain is given); without AE, the combustion analysis (or the crank
        speed)."""
        if self.events is not None and self.ae is not None:
            return self.events.plot(self.ae, gain_dB=gain_dB)
        if self.combustion is not None:
            return self.combustion.plot()
        return self.crank.plot()

    def to_dataframe(self) -> Any:
        if self.events is None:
            return self.crank.to_dataframe()
        return self.events.to_dataframe()

    def _repr_html_(self) -> str:
        head = (f"<b>Processed {html.escape(self.recording_id)}</b>: {self.crank.n_cycles} cycles, "
                f"{self.crank.rpm_mean:.1f} rpm, clipped {100 * self.clipped_fraction:.3g} %<br>")
        if self.events is None:
            return head + html.escape("; ".join(self.skipped))
        from aetool.signal.events import events_html

        steps = " → ".join(html.escape(str(h.get("step", "?"))) for h in self.history)
        return (head + f"applied: {steps or 'nothing'}<br>"
                + events_html(self.events, self.ae.attrs.get("gain_dB")))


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


def run(recording: Recording, config: PipelineConfig | None = None, progress: bool = True,
        windows: Sequence[Sequence[float]] | None = None) -> ProcessResult:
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
    pool = ThreadPoolExecutor(1, thread_name_prefix="aetool-crank")
    crank_future = pool.submit(crank_angle, recording, **{**cfg.crank, "chunk_samples": chunk})
    try:
        return _run_with_crank(recording, cfg, crank_future, progress, versions, history, warn, chunk)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _mask_gaps(binner: EnergyBinner, gaps: list[tuple[int, int]], ae: Channel, cfg: PipelineConfig,
               fs: float, dn_settings: Any, warn: list[str]) -> None:
    """Leave the bins of non-finite AE runs out of the angle-domain products, widened by how
    far the high-pass and the wavelet transform carry a sample, and say so."""
    reach = 0
    if cfg.highpass.enabled:
        reach += lookahead_samples(design_highpass(cfg.highpass.cutoff_hz, fs, cfg.highpass.order))
    if cfg.denoise.enabled:
        reach += block_margin(dn_settings.wavelet, dn_settings.level)
    masked = sum(binner.mask_samples(a - reach, b + reach) for a, b in gaps)
    missing = sum(b - a for a, b in gaps)
    msg = (f"AE channel {ae.name!r}: {missing} non-finite samples in {len(gaps)} run(s) "
           f"({1e3 * missing / fs:.3g} ms) left out of the angle-domain products: {masked} "
           f"cycle×angle bins masked")
    warn.append(msg)
    warnings.warn(msg, stacklevel=3)


def _run_with_crank(recording: Recording, cfg: PipelineConfig, crank_future: Future, progress: bool,
                    versions: dict[str, str], history: list[dict[str, Any]], warn: list[str],
                    chunk: int) -> ProcessResult:
    ae: Channel = recording[cfg.channel] if cfg.channel else recording.channel("ae")
    n = ae.n_samples
    fs = ae.fs_hz
    clip = ClipMeter(ae.raw_dtype, cfg.clipping.min_run)
    dn_settings = cfg.denoise.settings()

    gaps: list[tuple[int, int]] = []  # runs of non-finite AE samples (start, stop)

    def source() -> Any:
        for s in range(0, n, chunk):
            raw = ae.raw(s, min(n, s + chunk))
            clip.add(raw)
            x = np.multiply(raw, ae.scale, dtype=np.float64)  # widen and scale in one pass
            if ae.offset != 0.0:
                x += ae.offset
            if x.dtype.kind == "f" and not np.isfinite(x).all():
                # a dropout (NaN run) would spread through the recursive filter into every
                # later sample: zero it for the filters, remember it, mask its bins after
                bad = ~np.isfinite(x)
                edges = np.flatnonzero(np.diff(np.concatenate(([0], bad.view(np.int8), [0]))))
                for a, b in zip(edges[::2], edges[1::2], strict=True):
                    if gaps and gaps[-1][1] == s + a:
                        gaps[-1] = (gaps[-1][0], s + b)
                    else:
                        gaps.append((s + a, s + b))
                x[bad] = 0.0
            yield s, x

    stream = source()
    if cfg.highpass.enabled:
        stream = highpass_blocks(stream, n, fs, cfg.highpass.cutoff_hz, cfg.highpass.order,
                                 cfg.highpass.zero_phase, core=chunk)
    if cfg.dtype == "float32":
        # after the recursive filter (kept in float64), the wavelet transform and the STFT run in
        # float32: its 24-bit mantissa is finer than a 16-bit ADC's steps, and halves their cost
        stream = ((s, b.astype(np.float32)) for s, b in stream)
    if cfg.threads:
        stream = threaded(stream)
    if cfg.denoise.enabled:
        stream = denoise_blocks(stream, n, dn_settings, core=chunk)
        if cfg.threads:
            stream = threaded(stream)
    first = next(stream, None)  # starts the filter threads; they run ahead while the crank decodes
    try:
        ca = crank_future.result()
    except BaseException:
        stream.close()
        raise
    history.append(history_entry("crank_angle", {**ca.settings, "source": ca.source, **versions}))
    warn.extend(ca.diagnostics.get("warnings", []))
    for w in ca.diagnostics.get("warnings", []):
        warnings.warn(w, stacklevel=2)
    if first is not None:
        stream = itertools.chain([first], stream)
    binner = EnergyBinner(ca, fs, ae.t0_s, cfg.angle.bin_deg)
    stft_stream = spectrum = None
    if cfg.stft.enabled:
        sft = make_stft(fs, cfg.stft.nperseg, cfg.stft.hop, cfg.stft.window)
        stft_stream = StftStream(sft, n)
        spectrum = AngleSpectrum(ca, sft, ae.t0_s, cfg.stft.bin_deg, cfg.stft.bands_hz)
    with progress_bar(total=n, desc=f"process {recording.id}", unit="S", unit_scale=True, enabled=progress) as bar:
        for start, block in stream:
            binner.add(start, block)
            if stft_stream is not None:
                p, power = stft_stream.add(block)
                if p.size:
                    spectrum.add(p, power)
            bar.update(block.size)
        if stft_stream is not None:
            p, power = stft_stream.finish()
            if p.size:
                spectrum.add(p, power)
    if cfg.highpass.enabled:
        sos = design_highpass(cfg.highpass.cutoff_hz, fs, cfg.highpass.order)
        history.append(history_entry("highpass", {**asdict(cfg.highpass), "channel": ae.name,
                                                  "lookahead_samples": lookahead_samples(sos), **versions}))
    if cfg.denoise.enabled:
        history.append(history_entry("denoise", {**asdict(cfg.denoise), "channel": ae.name,
                                                 "block_margin": block_margin(dn_settings.wavelet, dn_settings.level),
                                                 "chunk_samples": chunk, **versions}))
    if gaps:
        _mask_gaps(binner, gaps, ae, cfg, fs, dn_settings, warn)
    matrix = binner.result(quantity=f"AE RMS ({ae.name})", unit=ae.unit)
    history.append(history_entry("angle_bins", {"bin_deg": cfg.angle.bin_deg, "channel": ae.name,
                                                "statistic": "rms", **versions}))
    stft_products = None
    if spectrum is not None:
        stft_products = spectrum.result(unit=ae.unit)
        history.append(history_entry("stft", {**asdict(cfg.stft), "scaling": "psd onesided2X", **versions}))
    events = detect_events(matrix, cfg.events)
    history.append(history_entry("events", {**asdict(cfg.events), **versions}))

    frac = clip.fraction
    if frac > cfg.clipping.warn_fraction:
        msg = f"AE channel {ae.name!r} clipped: {100 * frac:.4g} % of samples at full scale"
        warn.append(msg)
        warnings.warn(msg, stacklevel=2)
    pressure = None
    if recording.has_role("pressure"):
        pressure = angle_grid(recording.channel("pressure"), ca, cfg.angle.channel_bin_deg, chunk)
        history.append(history_entry("resample_pressure", {"bin_deg": cfg.angle.channel_bin_deg,
                                                           "antialias_taps": pressure.attrs["antialias_taps"]}))
    speed = speed_matrix(ca, cfg.angle.channel_bin_deg)
    combustion = _combustion(recording, pressure, history, warn)
    return ProcessResult(recording.id, ca, matrix, events, pressure, speed, stft_products, frac, tuple(warn),
                         tuple(history), cfg, combustion)


# ---------------------------------------------------------------------- without AE, combustion


def _run_without_ae(recording: Recording, cfg: PipelineConfig, versions: dict[str, str],
                    history: list[dict[str, Any]], warn: list[str], chunk: int) -> ProcessResult:
    """Encoder (+ pressure) recordings: crank angle, speed, pressure per cycle and the
    combustion analysis; the AE products are skipped with one line saying why."""
    have = ", ".join(f"{c.name} ({c.role})" for c in recording.channels.values())
    skipped = (f"AE products (RMS per crank angle, STFT, events) skipped: recording {recording.id!r} "
               f"has no 'ae' channel ({have})",)
    ca = crank_angle(recording, **{**cfg.crank, "chunk_samples": chunk})
    history.append(history_entry("crank_angle", {**ca.settings, "source": ca.source, **versions}))
    warn.extend(ca.diagnostics.get("warnings", []))
    for w in ca.diagnostics.get("warnings", []):
        warnings.warn(w, stacklevel=2)
    pressure = None
    if recording.has_role("pressure"):
        pressure = angle_grid(recording.channel("pressure"), ca, cfg.angle.channel_bin_deg, chunk)
        history.append(history_entry("resample_pressure", {"bin_deg": cfg.angle.channel_bin_deg,
                                                           "antialias_taps": pressure.attrs["antialias_taps"]}))
    speed = speed_matrix(ca, cfg.angle.channel_bin_deg)
    combustion = _combustion(recording, pressure, history, warn)
    return ProcessResult(recording.id, ca, None, None, pressure, speed, None, 0.0, tuple(warn), tuple(history),
                         cfg, combustion, skipped)


def _combustion(recording: Recording, pressure: CycleMatrix | None, history: list[dict[str, Any]],
                warn: list[str]) -> Any:
    """Combustion metrics of the pressure per cycle; a pressure that cannot be analysed (a
    voltage without a scale, no compression peak) is a warning, not a failed run."""
    if pressure is None or pressure.n_cycles == 0:
        return None
    from aetool.engine.combustion import CombustionSettings, EngineGeometry, analyse_cycles

    name = recording.channel("pressure").name
    engine_table = dict(recording.attrs.get("engine", {}) or {}) if isinstance(recording.attrs, Mapping) else {}
    try:
        geometry = EngineGeometry.from_table(engine_table)
        settings = CombustionSettings()
        result = analyse_cycles(pressure.angle_deg, pressure.values, pressure.unit, pressure.cycles, geometry,
                                settings, name)
    except InputError as exc:
        msg = f"combustion metrics skipped: {exc}"
        warn.append(msg)
        warnings.warn(msg, stacklevel=3)
        return None
    warn.extend(result.warnings)
    for w in result.warnings:
        warnings.warn(w, stacklevel=3)
    history.append(history_entry("combustion", {**asdict(settings), **asdict(geometry), "model": result.method}))
    return result


def process_store(
    store_path: str | Path,
    rec_ids: Sequence[str] | None = None,
    config: PipelineConfig | None = None,
    progress: bool = True,
    windows: Sequence[Sequence[float]] | None = None,
    wait_s: float | None = None,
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
    """
    from aetool.names import check_name
    from aetool.store import (
        DEFAULT_WAIT_S,
        open_store,
        transaction,
        tree_nbytes,
    )

    cfg = (config or PipelineConfig()).with_windows(windows)
    results = []
    read_generation: dict[str, int] = {}
    with open_store(store_path) as store:
        for rec_id in (list(rec_ids) if rec_ids else store.ids):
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
    with transaction(store_path, DEFAULT_WAIT_S if wait_s is None else wait_s, need_bytes=need) as writer:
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
