"""``synthesize``: a single-cylinder diesel bench recording with its ground truth."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aetool._version import __version__
from aetool.errors import InputError
from aetool.formats.base import Signal
from aetool.synth import engine
from aetool.synth.config import REFERENCE_RPM, REFERENCE_TORQUE_NM, SynthConfig
from aetool.synth.crank import CYCLE, CrankMotion
from aetool.synth.signals import (
    BandNoise,
    PinkNoise,
    Transient,
    burst_envelope_peak,
    burst_waveform,
    pulse_train_level,
    quantize,
    ring_waveform,
    speed_rpm,
)

#: samples per generated block (fixed: the random streams depend on it)
BLOCK = 1 << 18
#: ADC steps of the channels other than AE (int16 codes)
LSB_MARKER_V = 10.0 / 32768  # encoder, cam, tdc: ±10 V input
LSB_PRESSURE_BAR = 0.005  # ±163.8 bar
LSB_SPEED_RPM = 0.125  # ±4096 rpm
#: relative weights of the liner modes in a slap's ringing (the 2nd mode, 1229 Hz, dominates
#: the liner response in Li et al. 2017 Fig. 5)
SLAP_MODE_WEIGHTS = (0.6, 1.0, 0.5, 0.35)
#: spacing of the angle table in the truth file, °
TABLE_STEP_DEG = 0.5

# random-stream identifiers (a channel's stream never depends on another's)
_S_SETUP, _S_WHITE, _S_PINK, _S_FRICTION, _S_MAINS = 1, 2, 3, 4, 5
_S_ENCODER, _S_CAM, _S_TDC, _S_PRESSURE, _S_SPEED, _S_BURST, _S_SPIKES = 6, 7, 8, 9, 10, 11, 12
_S_GLITCH = 13
#: ADC step of a pressure sensor recorded in volts (±10 V input)
LSB_PRESSURE_V = 10.0 / 32768


def sample_count(n_main: int, fs_main_hz: float, fs_hz: float) -> int:
    """Samples of a channel at ``fs_hz`` spanning the same time as ``n_main`` samples at ``fs_main_hz``.

    The count is taken in exact rational arithmetic on the two rates (each float converted
    exactly), so that a channel at the main rate gets ``n_main`` samples by construction and a
    slower one the samples at ``k / fs_hz ≤ (n_main − 1) / fs_main_hz``: rounding the duration
    in floating point first loses a sample for some lengths and rates.

    Parameters
    ----------
    n_main : int
        Samples of the main (AE, encoder) channels, ≥ 1.
    fs_main_hz : float
        Their sample rate [Hz].
    fs_hz : float
        The channel's sample rate [Hz], ≤ ``fs_main_hz``.

    Returns
    -------
    int
        ``floor((n_main − 1) · fs_hz / fs_main_hz) + 1`` samples, exact.
    """
    return math.floor(Fraction(n_main - 1) * Fraction(fs_hz) / Fraction(fs_main_hz)) + 1


@dataclass
class SynthResult:
    """A simulated recording: its signals (raw int16 ADC codes with scaling), ground truth and
    channel map.

    Attributes
    ----------
    config : SynthConfig
    signals : list of Signal
        ``AE`` (V), ``Encoder`` (V), ``Cam`` (V), ``TDC`` (V, N-ppr wheels only),
        ``Pressure`` (bar, absolute) and ``Speed`` (rpm); int16 codes, physical value
        ``raw * scale + offset``.
    truth : dict
        JSON-able ground truth (see :func:`synthesize`).
    channel_map_text : str
        Channel-map TOML for a format that keeps the names and the scaling of the signals.
    """

    config: SynthConfig
    signals: list[Signal]
    truth: dict[str, Any]
    channel_map_text: str
    motion: CrankMotion

    def true_angle_deg(self, t_s: NDArray) -> NDArray:
        """Unwrapped true crank angle in degrees at times ``t_s`` (s after the first sample):
        0 = gas-exchange TDC of cycle 0, 360 = its combustion TDC.

        Parameters
        ----------
        t_s : ndarray
            Times after the first sample, s.

        Returns
        -------
        ndarray
            True unwrapped crank angle, deg.
        """
        return self.motion.angle_deg(t_s)

    def true_time_s(self, theta_deg: NDArray) -> NDArray:
        """Inverse of :meth:`true_angle_deg`: time in s at unwrapped angle ``theta_deg``.

        Parameters
        ----------
        theta_deg : ndarray
            Unwrapped crank angles, deg.

        Returns
        -------
        ndarray
            Times after the first sample, s.
        """
        return self.motion.time_s(theta_deg)

    def signal(self, name: str) -> Signal:
        """One simulated channel by name.

        Parameters
        ----------
        name : str
            ``"AE"``, ``"Encoder"``, ``"Cam"``, ``"TDC"``, ``"Pressure"`` or ``"Speed"``.

        Returns
        -------
        Signal
            Its raw codes, rate and scaling.

        Raises
        ------
        InputError
            No channel of that name.
        """
        for sig in self.signals:
            if sig.name == name:
                return sig
        raise KeyError(name)


Allocator = Callable[[str, int], NDArray]


def _memory(name: str, n: int) -> NDArray:
    return np.empty(n, dtype=np.int16)


def _memmap_allocator(folder: Path) -> Allocator:
    def alloc(name: str, n: int) -> NDArray:
        return np.lib.format.open_memmap(
            folder / f"{name}.npy", mode="w+", dtype=np.int16, shape=(n,)
        )

    return alloc


def synthesize(
    config: SynthConfig | None = None,
    *,
    single_rate: bool = False,
    scratch_dir: Path | None = None,
    progress: bool = False,
    **overrides: Any,
) -> SynthResult:
    """Simulate a bench recording of the QCH1125 single-cylinder diesel with ground truth.

    Parameters
    ----------
    config : SynthConfig, optional
        The recording to simulate (defaults: 1800 rpm, 40 Nm, 6 cycles, 1 MHz, 60-2 wheel).
    single_rate : bool
        Give every channel the AE rate ``fs_hz`` (CSV, binary, WAV); otherwise pressure and
        speed come at ``pressure_fs_hz`` / ``speed_fs_hz``.
    scratch_dir : Path, optional
        Generate the channels block by block into ``.npy`` memory maps in this folder instead
        of RAM (minutes of MHz data); the signals' arrays are then those maps.
    progress : bool
        Show a progress bar on stderr.
    **overrides
        Fields of :class:`SynthConfig` to replace (``synthesize(rpm=1000, torque_Nm=10)``).

    Returns
    -------
    SynthResult
        Signals, ground truth (``truth``) and channel map. ``truth`` holds ``rpm_mean`` (from
        the true angle), ``torque_Nm``, ``tdc_offset_deg``, ``wheel``, ``fs_hz``,
        ``start_angle_deg``, ``events`` (name, nominal and per-cycle angles and times,
        amplitudes), ``cycle_boundaries_s`` (times of every 0°/720° crossing), the angle
        table ``angle_table`` (t_s, theta_deg every 0.5°: linear interpolation gives the true
        angle to better than 0.001°), ``slaps``, ``pressure``, ``speed``,
        ``clipping_fraction``, ``aetool_version`` and ``config``.
    """
    try:
        cfg = replace(config or SynthConfig(), **overrides)
    except TypeError as exc:
        raise InputError(f"synth: {exc}") from exc
    return _Synth(cfg, single_rate, scratch_dir, progress).run()


class _Synth:
    def __init__(
        self, cfg: SynthConfig, single_rate: bool, scratch: Path | None, progress: bool
    ) -> None:
        self.cfg = cfg
        self.single_rate = single_rate
        self.alloc: Allocator = _memmap_allocator(Path(scratch)) if scratch else _memory
        self.show_progress = progress
        setup = np.random.default_rng([cfg.seed, _S_SETUP])
        start = cfg.start_angle_deg
        if start is None:
            start = float(setup.uniform(0.0, CYCLE))
        self.start_deg = float(start)
        self.setup_rng = setup
        self.shape = engine.speed_shape(
            cfg.rpm,
            cfg.torque_Nm,
            cfg.flywheel_inertia_kgm2,
            cfg.piston_mass_kg,
            cfg.speed_fluctuation,
        )
        self.motion = CrankMotion(
            self.shape.theta_deg, self.shape.ratio, cfg.rpm, cfg.ramp_rpm_per_s, self.start_deg
        )
        # cycle 0 holds the start; complete cycles follow, then the tail
        self.first_full = 0 if self.start_deg == 0.0 else 1
        self.end_deg = CYCLE * (self.first_full + cfg.cycles) + cfg.tail_deg
        t_end = float(self.motion.time_s(self.end_deg))
        if not math.isfinite(t_end):
            raise InputError(
                f"synth ramp_rpm_per_s = {cfg.ramp_rpm_per_s}: the engine stops before "
                f"{cfg.cycles} cycles; expected a gentler run-down or fewer cycles"
            )
        self.n = math.floor(t_end * cfg.fs_hz) + 1
        self.duration_s = (self.n - 1) / cfg.fs_hz
        self.pressure_trace, self.heat_J = engine.cylinder_pressure(cfg.rpm, cfg.torque_Nm)

    # ------------------------------------------------------------------ helpers
    def _cycle_range(self) -> range:
        return range(0, int(self.end_deg // CYCLE) + 1)

    def _blocks(self, n: int, bar: Any) -> Any:
        for n0 in range(0, n, BLOCK):
            n1 = min(n, n0 + BLOCK)
            yield n0, n1
            if bar is not None:
                bar.update(n1 - n0)

    # ------------------------------------------------------------------ events
    def _event_amplitude_factor(self, scaling: str, angle_deg: float) -> float:
        cfg = self.cfg
        if scaling == "none":
            return 1.0
        ref, _ = engine.cylinder_pressure(REFERENCE_RPM, REFERENCE_TORQUE_NM)
        here = self.pressure_trace.gauge(angle_deg) / ref.gauge(angle_deg)
        if scaling == "pressure":
            return float(here)
        return float(here * cfg.rpm / REFERENCE_RPM)

    def _events(self) -> tuple[list[Transient], list[dict[str, Any]]]:
        cfg = self.cfg
        rng = self.setup_rng
        transients: list[Transient] = []
        truth = []
        for ie, ev in enumerate(cfg.events):
            factor = self._event_amplitude_factor(ev.scaling, ev.angle_deg)
            nominal_amp = ev.amplitude_V * factor
            rows: dict[str, list[float]] = {
                "cycles": [],
                "per_cycle_deg": [],
                "per_cycle_t_s": [],
                "per_cycle_amplitude_V": [],
            }
            for k in self._cycle_range():
                jitter = float(rng.normal(0.0, ev.jitter_deg)) if ev.jitter_deg > 0 else 0.0
                amp = nominal_amp * max(0.1, 1.0 + ev.amplitude_jitter * float(rng.normal()))
                theta = CYCLE * k + ev.angle_deg + jitter
                t_peak = float(self.motion.time_s(theta))
                if not (0.0 < t_peak < self.duration_s):
                    continue
                t0 = t_peak - burst_envelope_peak(ev.rise_s, ev.decay_s)
                transients.append(
                    Transient(
                        t0,
                        12.0 * ev.decay_s,
                        "burst",
                        amp,
                        t_peak,
                        ev.rise_s,
                        ev.decay_s,
                        (_S_BURST, ie, k),
                    )
                )
                rows["cycles"].append(k)
                rows["per_cycle_deg"].append(round(theta - CYCLE * k, 6))
                rows["per_cycle_t_s"].append(round(t_peak, 10))
                rows["per_cycle_amplitude_V"].append(round(amp, 6))
            per = rows["per_cycle_deg"]
            truth.append(
                {
                    "name": ev.name,
                    "nominal_deg": ev.angle_deg,
                    "mean_deg": round(float(np.mean(per)), 6) if per else None,
                    "amplitude_V": round(nominal_amp, 6),
                    "rise_s": ev.rise_s,
                    "decay_s": ev.decay_s,
                    "jitter_deg": ev.jitter_deg,
                    "scaling": ev.scaling,
                    **rows,
                }
            )
        return transients, truth

    def _slaps(self) -> tuple[list[Transient], dict[str, Any]]:
        """Impacts at the side-thrust sign changes (Li et al. 2017 §2: impacts A–F)."""
        cfg = self.cfg
        th = np.arange(0.0, CYCLE, 0.05)

        def crossings(rpm: float, torque: float) -> tuple[NDArray, NDArray]:
            fy = engine.side_thrust_N(th, rpm, torque, cfg.piston_mass_kg)
            s = np.signbit(fy)
            idx = np.nonzero(s != np.roll(s, -1))[0]
            j = (idx + 1) % th.size
            frac = fy[idx] / (fy[idx] - fy[j])
            ang = th[idx] + frac * 0.05
            rate = np.abs(fy[j] - fy[idx]) / 0.05 * 6.0 * rpm  # N/s
            return ang, rate

        ang, rate = crossings(cfg.rpm, cfg.torque_Nm)
        _, ref_rate = crossings(REFERENCE_RPM, REFERENCE_TORQUE_NM)
        # a side force ramping at dF/dt drives the piston across its clearance c: x = Ḟt³/(6m),
        # so it hits the liner at v = Ḟt²/(2m) with t = (6mc/Ḟ)^(1/3), i.e. v ∝ Ḟ^(1/3); the
        # ringing amplitude is taken ∝ impact velocity
        amps = cfg.slap_V * np.cbrt(rate / ref_rate.max())
        weights = np.array(
            SLAP_MODE_WEIGHTS[: len(cfg.slap_modes_hz)]
            + (0.35,) * max(0, len(cfg.slap_modes_hz) - len(SLAP_MODE_WEIGHTS))
        )
        weights = weights / weights.sum()
        ring_s = 8.0 / (cfg.slap_damping * 2 * np.pi * min(cfg.slap_modes_hz))
        out = []
        for k in self._cycle_range():
            for a, amp in zip(ang, amps):
                t0 = float(self.motion.time_s(CYCLE * k + a))
                if math.isfinite(t0) and t0 < self.duration_s and t0 + ring_s > 0:
                    out.append(Transient(t0, ring_s, "ring", float(amp)))
        self.slap_weights = weights
        return out, {
            "angles_deg": np.round(ang, 4).tolist(),
            "amplitude_V": np.round(amps, 6).tolist(),
            "modes_hz": list(cfg.slap_modes_hz),
        }

    def _overrange(self, avoid: list[Transient]) -> list[Transient]:
        """Spurious bursts that clip the ADC, placed away from the configured events."""
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, _S_BURST, 999])
        out: list[Transient] = []
        tries = 0
        while len(out) < cfg.overrange_bursts and tries < 1000 * (cfg.overrange_bursts + 1):
            tries += 1
            t = float(rng.uniform(0.0, self.duration_s))
            if any(abs(t - e.t_peak_s) < 3e-3 for e in avoid + out):
                continue
            out.append(
                Transient(
                    t - burst_envelope_peak(20e-6, 150e-6),
                    12 * 150e-6,
                    "burst",
                    cfg.overrange_V,
                    t,
                    20e-6,
                    150e-6,
                    (_S_BURST, 999, len(out)),
                )
            )
        return out

    # ------------------------------------------------------------------ channels
    def _ae(self, transients: list[Transient], bar: Any) -> tuple[NDArray, int]:
        cfg = self.cfg
        fs = cfg.fs_hz
        out = self.alloc("AE", self.n)
        white = np.random.default_rng([cfg.seed, _S_WHITE])
        pink = PinkNoise(np.random.default_rng([cfg.seed, _S_PINK]))
        friction = BandNoise(np.random.default_rng([cfg.seed, _S_FRICTION]), fs, 100e3, 400e3)
        mains_rng = np.random.default_rng([cfg.seed, _S_MAINS])
        mains = [
            (h, cfg.mains_V * a, float(mains_rng.uniform(0, 2 * np.pi)))
            for h, a in ((1, 1.0), (3, 0.3), (5, 0.15))
        ]
        lsb = cfg.adc_full_scale_V / 32768.0
        starts = np.array([tr.t0_s for tr in transients])
        ends = np.array([tr.t0_s + tr.duration_s for tr in transients])
        clipped = 0
        for n0, n1 in self._blocks(self.n, bar):
            t = np.arange(n0, n1) / fs
            theta = self.motion.angle_deg(t)
            v = cfg.noise_white_V * white.standard_normal(n1 - n0)
            v += cfg.noise_pink_V * pink(n1 - n0)
            if cfg.mains_hz > 0:
                for h, a, ph in mains:
                    v += a * np.sin(2 * np.pi * h * cfg.mains_hz * t + ph)
            # friction AE ∝ sliding speed (Li et al. 2017 §4.3 and refs. 26, 27)
            speed = np.abs(engine.piston_speed(theta, cfg.rpm))
            speed *= self.motion.speed_deg_s(t) / (6.0 * cfg.rpm)
            v += cfg.friction_V * (speed / 10.0) * friction(n1 - n0)
            live = np.nonzero((starts < t[-1]) & (ends > t[0]))[0]
            for i in live:
                tr = transients[i]
                a = max(n0, math.ceil(tr.t0_s * fs))
                b = min(n1, math.floor((tr.t0_s + tr.duration_s) * fs) + 1)
                if b <= a:
                    continue
                ts = t[a - n0 : b - n0]
                if tr.kind == "burst":
                    v[a - n0 : b - n0] += burst_waveform(tr, ts, fs, cfg.seed)
                else:
                    v[a - n0 : b - n0] += ring_waveform(
                        tr, ts, cfg.slap_modes_hz, cfg.slap_damping, self.slap_weights
                    )
            out[n0:n1], c = quantize(v, lsb)
            clipped += c
        return out, clipped

    def _marker(
        self,
        name: str,
        stream: int,
        level: Callable[[NDArray, NDArray], NDArray],
        bar: Any,
        spikes: bool = False,
    ) -> NDArray:
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, stream])
        spike_rng = np.random.default_rng([cfg.seed, _S_SPIKES])
        out = self.alloc(name, self.n)
        for n0, n1 in self._blocks(self.n, bar):
            t = np.arange(n0, n1) / cfg.fs_hz
            theta = self.motion.angle_deg(t)
            w = self.motion.speed_deg_s(t)
            v = cfg.encoder_high_V * level(theta, w)
            v += cfg.encoder_noise_V * rng.standard_normal(n1 - n0)
            if spikes and cfg.encoder_spikes_per_s > 0:
                k = spike_rng.poisson(cfg.encoder_spikes_per_s * (n1 - n0) / cfg.fs_hz)
                where = spike_rng.integers(0, n1 - n0, size=k)
                v[where] += spike_rng.choice([-1.0, 1.0], size=k) * 0.6 * cfg.encoder_high_V
            out[n0:n1], _ = quantize(v, LSB_MARKER_V)
        return out

    def _encoder(
        self,
        all_teeth: Callable[[NDArray, NDArray], NDArray],
        weak: Callable[[NDArray, NDArray], NDArray] | None,
        first_edge: float,
        bar: Any,
    ) -> tuple[NDArray, list[float]]:
        """The crank-wheel pickup with its impairments (see :class:`SynthConfig`): amplitude
        modulation along the revolution, a weak tooth, a VR sensor's speed-proportional
        bipolar output, reversed polarity, glitch pulses, hum, spikes and noise."""
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, _S_ENCODER])
        spike_rng = np.random.default_rng([cfg.seed, _S_SPIKES])
        glitch_rng = np.random.default_rng([cfg.seed, _S_GLITCH])
        hum_phase = float(np.random.default_rng([cfg.seed, _S_MAINS, 1]).uniform(0, 2 * np.pi))
        out = self.alloc("Encoder", self.n)
        glitch_times: list[float] = []
        omega_ref = 6.0 * cfg.rpm
        width_n = max(1, round(cfg.encoder_glitch_width_s * cfg.fs_hz))
        for n0, n1 in self._blocks(self.n, bar):
            t = np.arange(n0, n1) / cfg.fs_hz
            theta = self.motion.angle_deg(t)
            w = self.motion.speed_deg_s(t)
            level = all_teeth(theta, w)
            if weak is not None:
                level = level - (1.0 - cfg.weak_tooth_amplitude) * weak(theta, w)
            amp = cfg.encoder_high_V * np.ones_like(t)
            if cfg.tooth_amplitude_modulation > 0:
                wheel = np.deg2rad(np.mod(theta - first_edge, 360.0))
                amp *= 1.0 + cfg.tooth_amplitude_modulation * np.sin(wheel)
            if cfg.encoder_sensor == "vr":
                # a VR pickup's EMF is ∝ dΦ/dt = ω dΦ/dθ: amplitude grows with speed
                v = amp * (w / omega_ref) * (2.0 * level - 1.0)
                v = -v if cfg.encoder_inverted else v
            else:
                v = amp * level
                v = cfg.encoder_high_V - v if cfg.encoder_inverted else v
            v += cfg.encoder_noise_V * rng.standard_normal(n1 - n0)
            if cfg.encoder_hum_V > 0 and cfg.mains_hz > 0:
                v += cfg.encoder_hum_V * np.sin(2 * np.pi * cfg.mains_hz * t + hum_phase)
            if cfg.encoder_glitches_per_rev > 0:
                rate = cfg.encoder_glitches_per_rev * cfg.rpm / 60.0  # 1/s
                k = glitch_rng.poisson(rate * (n1 - n0) / cfg.fs_hz)
                for i in np.sort(glitch_rng.integers(0, max(1, n1 - n0 - width_n), size=k)):
                    v[i : i + width_n] += 0.9 * cfg.encoder_high_V
                    glitch_times.append(round(float(t[i]), 9))
            if cfg.encoder_spikes_per_s > 0:
                k = spike_rng.poisson(cfg.encoder_spikes_per_s * (n1 - n0) / cfg.fs_hz)
                where = spike_rng.integers(0, n1 - n0, size=k)
                v[where] += spike_rng.choice([-1.0, 1.0], size=k) * 0.6 * cfg.encoder_high_V
            out[n0:n1], _ = quantize(v, LSB_MARKER_V)
        return out, glitch_times

    def _pressure(self, fs: float, bar: Any) -> NDArray:
        cfg = self.cfg
        n = sample_count(self.n, self.cfg.fs_hz, fs)
        rng = np.random.default_rng([cfg.seed, _S_PRESSURE])
        out = self.alloc("Pressure", n)
        for n0, n1 in self._blocks(n, None):
            theta = self.motion.angle_deg(np.arange(n0, n1) / fs)
            p = self.pressure_trace(theta) / 1e5
            p += cfg.pressure_noise_bar * rng.standard_normal(n1 - n0)
            if cfg.pressure_V_per_bar is None:
                out[n0:n1], _ = quantize(p, LSB_PRESSURE_BAR)
            else:
                volts = cfg.pressure_offset_V + cfg.pressure_V_per_bar * p
                out[n0:n1], _ = quantize(volts, LSB_PRESSURE_V)
        return out

    def _speed(self, fs: float) -> NDArray:
        """Analog speed channel: the true speed through a first-order low-pass (the
        frequency-to-voltage converter of a tachometer) plus noise."""
        from scipy import signal as sps

        cfg = self.cfg
        n = sample_count(self.n, self.cfg.fs_hz, fs)
        rng = np.random.default_rng([cfg.seed, _S_SPEED])
        out = self.alloc("Speed", n)
        a = math.exp(-1.0 / (fs * cfg.speed_tau_s))
        b_coef, a_coef = np.array([1.0 - a]), np.array([1.0, -a])
        zi = None
        for n0, n1 in self._blocks(n, None):
            rpm = speed_rpm(self.motion, np.arange(n0, n1) / fs)
            if zi is None:
                zi = sps.lfiltic(b_coef, a_coef, [rpm[0]], [rpm[0]])
            y, zi = sps.lfilter(b_coef, a_coef, rpm, zi=zi)
            y += cfg.speed_noise_rpm * rng.standard_normal(n1 - n0)
            out[n0:n1], _ = quantize(y, LSB_SPEED_RPM)
        return out

    # ------------------------------------------------------------------ run
    def run(self) -> SynthResult:
        cfg = self.cfg
        events, event_truth = self._events()
        if not cfg.ae:
            event_truth = []
        slaps, slap_truth = self._slaps()
        over = self._overrange(events)
        n_marker = (3 if cfg.wheel_missing == 0 else 2) - (0 if cfg.ae else 1)
        bar = None
        if self.show_progress:
            from aetool.progress import progress

            bar = progress(total=self.n * (1 + n_marker), desc="synth", unit="sa", unit_scale=True)
        ae, clipped = self._ae(events + slaps + over, bar) if cfg.ae else (None, 0)
        pitch = 360.0 / cfg.wheel_teeth
        present = np.ones(cfg.wheel_teeth, dtype=bool)
        if cfg.wheel_missing:
            present[cfg.wheel_teeth - cfg.wheel_missing :] = False
        first_edge = (-cfg.tdc_offset_deg) % 360.0
        width = cfg.tooth_duty * pitch

        def teeth(theta: NDArray, w: NDArray) -> NDArray:
            return pulse_train_level(
                theta, w, 360.0, first_edge, pitch, width, present, cfg.encoder_rise_s
            )

        def cam(theta: NDArray, w: NDArray) -> NDArray:
            return pulse_train_level(
                theta,
                w,
                CYCLE,
                cfg.cam_edge_deg,
                CYCLE,
                cfg.cam_width_deg,
                np.ones(1, dtype=bool),
                cfg.encoder_rise_s,
            )

        def tdc(theta: NDArray, w: NDArray) -> NDArray:
            return pulse_train_level(
                theta,
                w,
                360.0,
                first_edge,
                360.0,
                width,
                np.ones(1, dtype=bool),
                cfg.encoder_rise_s,
            )

        weak = None
        weak_deg = None
        if cfg.weak_tooth is not None:
            only = np.zeros(cfg.wheel_teeth, dtype=bool)
            only[cfg.weak_tooth] = True
            weak_deg = (first_edge + cfg.weak_tooth * pitch) % 360.0

            def weak(theta: NDArray, w: NDArray) -> NDArray:
                return pulse_train_level(
                    theta, w, 360.0, first_edge, pitch, width, only, cfg.encoder_rise_s
                )

        fs = cfg.fs_hz
        p_fs = fs if self.single_rate else cfg.pressure_fs_hz
        s_fs = fs if self.single_rate else cfg.speed_fs_hz
        lsb_ae = cfg.adc_full_scale_V / 32768.0
        encoder, glitches = self._encoder(teeth, weak, first_edge, bar)
        signals = [Signal("AE", ae, fs, "V", lsb_ae)] if ae is not None else []
        signals.append(Signal("Encoder", encoder, fs, "V", LSB_MARKER_V))
        if cfg.wheel_missing == 0:
            signals.append(
                Signal("TDC", self._marker("TDC", _S_TDC, tdc, bar), fs, "V", LSB_MARKER_V)
            )
        signals.append(Signal("Cam", self._marker("Cam", _S_CAM, cam, bar), fs, "V", LSB_MARKER_V))
        if cfg.pressure_V_per_bar is None:
            signals.append(
                Signal("Pressure", self._pressure(p_fs, bar), p_fs, "bar", LSB_PRESSURE_BAR)
            )
        else:
            signals.append(Signal("Pressure", self._pressure(p_fs, bar), p_fs, "V", LSB_PRESSURE_V))
        signals.append(Signal("Speed", self._speed(s_fs), s_fs, "rpm", LSB_SPEED_RPM))
        if bar is not None:
            bar.close()
        truth = self._truth(event_truth, slap_truth, clipped, first_edge, signals)
        truth["encoder"] = {
            "sensor": cfg.encoder_sensor,
            "inverted": cfg.encoder_inverted,
            "tooth_amplitude_modulation": cfg.tooth_amplitude_modulation,
            "weak_tooth": cfg.weak_tooth,
            "weak_tooth_edge_deg": weak_deg,
            "weak_tooth_amplitude": cfg.weak_tooth_amplitude
            if cfg.weak_tooth is not None
            else None,
            "glitch_times_s": glitches,
            "glitch_width_s": cfg.encoder_glitch_width_s,
            "noise_V": cfg.encoder_noise_V,
            "hum_V": cfg.encoder_hum_V,
        }
        truth["pressure"]["sensor"] = (
            {"unit": "bar"}
            if cfg.pressure_V_per_bar is None
            else {
                "unit": "V",
                "V_per_bar": cfg.pressure_V_per_bar,
                "offset_V": cfg.pressure_offset_V,
            }
        )
        truth["ae"] = cfg.ae
        return SynthResult(cfg, signals, truth, channel_map_toml(cfg, signals), self.motion)

    def _truth(
        self,
        events: list[dict[str, Any]],
        slaps: dict[str, Any],
        clipped: int,
        first_edge: float,
        signals: list[Signal],
    ) -> dict[str, Any]:
        cfg = self.cfg
        m = self.motion
        grid = np.arange(
            math.ceil(self.start_deg / TABLE_STEP_DEG) * TABLE_STEP_DEG,
            float(m.angle_deg(self.duration_s)),
            TABLE_STEP_DEG,
        )
        grid = np.concatenate([[self.start_deg], grid[grid > self.start_deg]])
        t_grid = m.time_s(grid)
        grid = np.append(grid, float(m.angle_deg(self.duration_s)))
        t_grid = np.append(t_grid, self.duration_s)
        boundaries = [
            {"cycle": k, "theta_deg": CYCLE * k, "t_s": round(float(m.time_s(CYCLE * k)), 10)}
            for k in range(1, int(grid[-1] // CYCLE) + 1)
        ]
        full = [
            k
            for k in self._cycle_range()
            if CYCLE * k >= self.start_deg and CYCLE * (k + 1) <= grid[-1]
        ]
        end_deg = float(grid[-1])
        shape = self.shape
        trace = self.pressure_trace
        return {
            "aetool_version": __version__,
            "rpm_mean": (end_deg - self.start_deg) / self.duration_s / 6.0,
            "rpm_nominal": cfg.rpm,
            "torque_Nm": cfg.torque_Nm,
            "tdc_offset_deg": cfg.tdc_offset_deg,
            "wheel": {
                "teeth": cfg.wheel_teeth,
                "missing": cfg.wheel_missing,
                "pitch_deg": 360.0 / cfg.wheel_teeth,
                "duty": cfg.tooth_duty,
                "first_tooth_edge_deg": first_edge,
                "tdc_marker": cfg.wheel_missing == 0,
                "cam_edge_deg": cfg.cam_edge_deg,
                "cam_width_deg": cfg.cam_width_deg,
                "edge_level_V": 0.5 * cfg.encoder_high_V,
            },
            "fs_hz": cfg.fs_hz,
            "samples": self.n,
            "duration_s": self.duration_s,
            "start_angle_deg": self.start_deg,
            "end_angle_deg": end_deg,
            "complete_cycles": full,
            "events": events,
            "cycle_boundaries": boundaries,
            "angle_table": {
                "step_deg": TABLE_STEP_DEG,
                "t_s": np.round(t_grid, 10).tolist(),
                "theta_deg": np.round(grid, 6).tolist(),
            },
            "speed": {
                "fluctuation": shape.fluctuation,
                "min_deg": float(shape.theta_deg[np.argmin(shape.ratio)]),
                "max_deg": float(shape.theta_deg[np.argmax(shape.ratio)]),
                "ramp_rpm_per_s": cfg.ramp_rpm_per_s,
            },
            "pressure": {
                "model": "aetool.engine.pressure.SingleZoneModel, heat release from torque",
                "peak_bar": trace.peak_Pa / 1e5,
                "peak_deg": round(trace.peak_deg, 6),
                "heat_release_J": self.heat_J,
                "friction_torque_Nm": engine.friction_torque_Nm(cfg.rpm),
            },
            "slaps": slaps,
            "clipping_fraction": clipped / self.n,
            "channels": [
                {
                    "name": s.name,
                    "fs_hz": s.fs_hz,
                    "unit": s.unit,
                    "scale": s.scale,
                    "samples": len(s.data),
                }
                for s in signals
            ],
            "config": cfg.to_dict(),
        }


_ROLE = {
    "AE": "ae",
    "Encoder": "encoder",
    "TDC": "tdc",
    "Cam": "cam",
    "Pressure": "pressure",
    "Speed": "speed",
}


def channel_map_toml(
    cfg: SynthConfig,
    signals: list[Signal],
    scaling: dict[str, tuple[float, float]] | None = None,
    sources: dict[str, str | int] | None = None,
    time_table: dict[str, Any] | None = None,
) -> str:
    """Channel-map TOML (``docs/files.md``, "Channel maps") for the simulated channels.

    ``scaling`` maps a signal name to the map's ``(scale, offset)`` (default: the format keeps
    the signal's own scaling, so the map adds none); ``sources`` to the name or index the file
    knows it by; ``time_table`` is written as ``[time]``.

    Parameters
    ----------
    cfg : SynthConfig
        The simulation (wheel and operating point).
    signals : list of Signal
        The channels as written.
    scaling : dict or None
        Signal name → the map's ``(scale, offset)``.
    sources : dict or None
        Signal name → the name or index the file knows it by.
    time_table : dict or None
        The ``[time]`` table, for text and raw formats.

    Returns
    -------
    str
        The map's TOML (it loads as ``cfg.wheel`` and the operating point).
    """
    scaling = scaling or {}
    sources = sources or {}
    wheel = cfg.wheel
    lines = [
        f"# aetool synth {__version__}: QCH1125 bench simulation, {cfg.rpm:g} rpm, "
        f"{cfg.torque_Nm:g} Nm, seed {cfg.seed}",
        f"# cam marker: rising edge at {cfg.cam_edge_deg:g}° of the 0–720° cycle",
        "",
    ]
    for sig in signals:
        role = _ROLE.get(sig.name, sig.name.lower())
        src = sources.get(sig.name, sig.name)
        scale, offset = scaling.get(sig.name, (1.0, 0.0))
        unit = sig.unit
        if sig.name == "Pressure" and sig.unit == "V" and cfg.pressure_V_per_bar:
            # the sensor's gain is known (calibration sheet), its offset is not: V → bar by
            # the gain alone, the absolute level is pegged in processing
            lines.append(
                f"# pressure sensor {cfg.pressure_V_per_bar:g} V/bar; offset unknown (pegged)"
            )
            scale, offset, unit = (
                scale / cfg.pressure_V_per_bar,
                offset / cfg.pressure_V_per_bar,
                "bar",
            )
        lines.append(f"[channels.{role}]")
        lines.append(f"source = {src}" if isinstance(src, int) else f'source = "{src}"')
        lines.append(f'unit = "{unit}"')
        if scale != 1.0 or offset != 0.0:
            lines.append(f"scale = {scale!r}")
            lines.append(f"offset = {offset!r}")
        lines.append("")
    if time_table:
        lines.append("[time]")
        for key, value in time_table.items():
            lines.append(f'{key} = "{value}"' if isinstance(value, str) else f"{key} = {value!r}")
        lines.append("")
    lines += [
        "[crank]",
        f"teeth = {wheel.teeth}",
        f"missing = {wheel.missing}",
        f"tdc_offset_deg = {wheel.tdc_offset_deg!r}",
        f'edge = "{wheel.edge}"',
        f'phase = "{wheel.phase}"',
        f"cam_angle_deg = {float(wheel.cam_angle_deg)!r}",
        f'threshold = "{wheel.threshold}"',
        "",
        "[engine]",
        f"rpm = {cfg.rpm!r}",
        f"torque_Nm = {cfg.torque_Nm!r}",
        "",
    ]
    return "\n".join(lines)
