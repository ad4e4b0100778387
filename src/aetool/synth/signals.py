"""Sample generators of the simulated channels, one block at a time.

Each generator owns its random stream and its filter states, so a channel comes out the same
whatever the block length the caller uses and whatever the other channels do; blocks follow
each other in order. Physical values are returned in float64; :func:`quantize` turns them into
int16 ADC codes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy import signal as sps

from aetool.synth.crank import CrankMotion

#: 10–90 % rise of ``0.5 (1 + tanh(t/τ))`` is ``2 atanh(0.8) τ``
_TANH_RISE = 2.0 * math.atanh(0.8)

#: Paul Kellet's "economy" pinking filter (−10 dB/decade over about three decades below
#: Nyquist): a standard 1/f approximation for audio-rate and higher noise synthesis
_PINK_B = np.array([0.049922035, -0.095993537, 0.050612699, -0.004408786])
_PINK_A = np.array([1.0, -2.494956002, 2.017265875, -0.522189400])


def quantize(value: NDArray, lsb: float) -> tuple[NDArray, int]:
    """int16 ADC codes of ``value`` with step ``lsb``; out-of-range samples clip at the int16
    limits like a saturating ADC. Returns the codes and how many samples clipped.

    Parameters
    ----------
    value : ndarray
        Physical values (the channel's unit).
    lsb : float
        ADC step (the channel's unit per code).

    Returns
    -------
    tuple of (ndarray, int)
        int16 codes and the number of clipped samples.
    """
    codes = np.rint(value / lsb)
    clipped = int(np.count_nonzero((codes > 32767) | (codes < -32768)))
    return np.clip(codes, -32768, 32767).astype(np.int16), clipped


def _noise_gain(b: NDArray, a: NDArray | None = None, sos: NDArray | None = None) -> float:
    """RMS of a filter's output for unit white input (L2 norm of its impulse response)."""
    imp = np.zeros(1 << 16)
    imp[0] = 1.0
    h = sps.sosfilt(sos, imp) if sos is not None else sps.lfilter(b, a, imp)
    return float(np.sqrt(np.sum(h * h)))


def smooth_step(distance_deg: NDArray, speed_deg_s: NDArray, rise_s: float) -> NDArray:
    """Edge of finite rise time: 0 → 1 as the crank passes an edge, 0.5 exactly on it.

    ``distance_deg`` is the signed crank angle past the edge; it is turned into time with the
    instantaneous speed because a pickup's rise time is electrical (seconds), not angular.

    Parameters
    ----------
    distance_deg : ndarray
        Signed crank angle past the edge, deg.
    speed_deg_s : ndarray
        Instantaneous crank speed, deg/s.
    rise_s : float
        10–90 % rise time, s.

    Returns
    -------
    ndarray
        Level 0–1.
    """
    return 0.5 * (1.0 + np.tanh(distance_deg / speed_deg_s * (_TANH_RISE / rise_s)))


@lru_cache(maxsize=16)
def _bandpass(fs_hz: float, lo_hz: float, hi_hz: float, order: int) -> tuple[NDArray, float]:
    hi_hz = min(hi_hz, 0.45 * fs_hz)  # the band shrinks under Nyquist at low sample rates
    lo_hz = min(lo_hz, 0.5 * hi_hz)
    sos = sps.butter(order, [lo_hz, hi_hz], btype="bandpass", fs=fs_hz, output="sos")
    return sos, _noise_gain(None, sos=sos)  # type: ignore[arg-type]


class BandNoise:
    """Gaussian noise band-passed by a Butterworth filter, unit RMS, continuous over blocks."""

    def __init__(
        self, rng: np.random.Generator, fs_hz: float, lo_hz: float, hi_hz: float, order: int = 4
    ) -> None:
        self.rng = rng
        self.sos, self.gain = _bandpass(float(fs_hz), float(lo_hz), float(hi_hz), order)
        self.zi = np.zeros((self.sos.shape[0], 2))

    def __call__(self, n: int) -> NDArray:
        y, self.zi = sps.sosfilt(self.sos, self.rng.standard_normal(n), zi=self.zi)
        return y / self.gain


class PinkNoise:
    """1/f noise of unit RMS (Kellet filter on white noise), continuous over blocks."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.gain = _noise_gain(_PINK_B, _PINK_A)
        self.zi = np.zeros(len(_PINK_A) - 1)

    def __call__(self, n: int) -> NDArray:
        y, self.zi = sps.lfilter(_PINK_B, _PINK_A, self.rng.standard_normal(n), zi=self.zi)
        return y / self.gain


@dataclass(frozen=True)
class Transient:
    """One transient added to the AE: a burst or a slap's ringing.

    ``t0_s`` is where its waveform starts; ``duration_s`` how long it lasts.
    """

    t0_s: float
    duration_s: float
    kind: str  # "burst" or "ring"
    amplitude_V: float
    t_peak_s: float = 0.0  # bursts: envelope peak time
    rise_s: float = 0.0
    decay_s: float = 0.0
    seed: tuple[int, ...] = ()


def burst_envelope_peak(rise_s: float, decay_s: float) -> float:
    """Time after onset of the maximum of ``exp(−τ/τd) − exp(−τ/τr)``, s.

    Parameters
    ----------
    rise_s : float
        Rise time constant τr, s.
    decay_s : float
        Decay time constant τd, s.

    Returns
    -------
    float
        Time of the peak after onset, s.
    """
    return math.log(decay_s / rise_s) * rise_s * decay_s / (decay_s - rise_s)


def burst_envelope(tau_s: NDArray, rise_s: float, decay_s: float) -> NDArray:
    """Double-exponential AE burst envelope, unit peak, zero before onset (τ < 0).

    The classic model of a single AE hit (fast rise through the sensor's response, exponential
    ring-down), e.g. Grosse & Ohtsu, *Acoustic Emission Testing*, 2008, ch. 3.

    Parameters
    ----------
    tau_s : ndarray
        Time after onset, s.
    rise_s : float
        Rise time constant, s.
    decay_s : float
        Decay time constant, s.

    Returns
    -------
    ndarray
        Envelope, peak 1 (dimensionless).
    """
    tp = burst_envelope_peak(rise_s, decay_s)
    norm = math.exp(-tp / decay_s) - math.exp(-tp / rise_s)
    tau = np.maximum(tau_s, 0.0)
    env = (np.exp(-tau / decay_s) - np.exp(-tau / rise_s)) / norm
    return np.where(tau_s > 0, env, 0.0)


def burst_waveform(tr: Transient, t_s: NDArray, fs_hz: float, base_seed: int) -> NDArray:
    """A burst's samples at times ``t_s`` (inside its span): envelope × 100–400 kHz carrier.

    The carrier is two tones in 100–400 kHz, at least 90 kHz apart (the resonances a
    wide-band AE sensor on a cast-iron liner rings at), plus 10 % band-limited noise. Their
    beat is faster than 10 µs, so the envelope — whose peak is the event's true angle — is a
    property of the burst and not of one noise draw.

    Parameters
    ----------
    tr : Transient
        The burst.
    t_s : ndarray
        Times of the samples inside the burst's span, s.
    fs_hz : float
        Sample rate, Hz.
    base_seed : int
        Recording seed (the burst's own stream derives from it).

    Returns
    -------
    ndarray
        Samples, V.
    """
    rng = np.random.default_rng([base_seed, *tr.seed])
    # below ~1.1 MS/s the 100–400 kHz band does not fit under Nyquist: the tones move down
    # with it (unchanged at and above 1 MS/s)
    hi = min(390e3, 0.45 * fs_hz)
    lo = min(130e3, 0.45 * hi)
    f1 = rng.uniform(lo, max(lo, min(190e3, hi - 100e3)))
    f = np.array([f1, min(hi, f1 + rng.uniform(90e3, 130e3))])
    ph = rng.uniform(0.0, 2.0 * np.pi, size=2)
    w = np.array([1.0, 0.6])
    tau = t_s - tr.t0_s
    tones = np.sum(w[:, None] * np.sin(2 * np.pi * f[:, None] * tau[None, :] + ph[:, None]), axis=0)
    # unit beat-averaged instantaneous amplitude, so that ``amplitude_V`` is the height of the
    # burst's (Hilbert) envelope at its peak
    tones /= float(np.mean(np.abs(w[0] + w[1] * np.exp(1j * np.linspace(0, 2 * np.pi, 720)))))
    # noise part: drawn on the burst's own full sample grid, so blocks agree sample by sample
    n_full = math.ceil(tr.duration_s * fs_hz) + 2
    band = BandNoise(rng, fs_hz, 100e3, 400e3)
    noise = band(n_full)
    idx = np.clip(np.rint(tau * fs_hz).astype(np.int64), 0, n_full - 1)
    carrier = 0.995 * tones + 0.1 * noise[idx]
    env = burst_envelope(
        t_s - (tr.t_peak_s - burst_envelope_peak(tr.rise_s, tr.decay_s)), tr.rise_s, tr.decay_s
    )
    return tr.amplitude_V * env * carrier


def ring_waveform(
    tr: Transient, t_s: NDArray, modes_hz: tuple[float, ...], damping: float, weights: NDArray
) -> NDArray:
    """Liner ringing after a piston slap: damped modes starting at the impact, t ≥ t0.

    An impulse on a lightly damped structure: ``Σ a_m e^{−ζ ω_m τ} sin(ω_m √(1−ζ²) τ)``;
    modes and damping per Li et al. (2017) §2 (first four liner modes 929–3129 Hz).

    Parameters
    ----------
    tr : Transient
        The slap.
    t_s : ndarray
        Times of the samples from the impact on, s.
    modes_hz : tuple of float
        Liner mode frequencies, Hz.
    damping : float
        Modal damping ratio.
    weights : ndarray
        Relative mode amplitudes.

    Returns
    -------
    ndarray
        Samples, V.
    """
    tau = t_s - tr.t0_s
    out = np.zeros_like(tau)
    live = tau >= 0
    tl = tau[live]
    for f, a in zip(modes_hz, weights):
        wn = 2 * np.pi * f
        out[live] += a * np.exp(-damping * wn * tl) * np.sin(wn * math.sqrt(1 - damping**2) * tl)
    return tr.amplitude_V * out


def pulse_train_level(
    theta_deg: NDArray,
    speed_deg_s: NDArray,
    period_deg: float,
    first_edge_deg: float,
    pitch_deg: float,
    width_deg: float,
    present: NDArray,
    rise_s: float,
) -> NDArray:
    """Level 0…1 of a train of pulses on a wheel (teeth or a single marker).

    Pulse ``k`` rises at ``first_edge_deg + k·pitch`` (mod ``period_deg``) and is
    ``width_deg`` wide; ``present[k]`` says whether it exists (missing teeth are ``False``).
    The current pulse and both neighbours are summed so that edges close to a block or
    pulse boundary are exact.

    Parameters
    ----------
    theta_deg : ndarray
        Unwrapped crank angles, deg.
    speed_deg_s : ndarray
        Crank speed at those angles, deg/s.
    period_deg : float
        Period of the train (360 for a wheel, 720 for a cam), deg.
    first_edge_deg : float
        Rising edge of pulse 0, deg.
    pitch_deg : float
        Pulse spacing, deg.
    width_deg : float
        Pulse width, deg.
    present : ndarray of bool
        Which pulses exist.
    rise_s : float
        Edge rise time, s.

    Returns
    -------
    ndarray
        Level 0–1.
    """
    n = len(present)
    phi = np.mod(theta_deg - first_edge_deg, period_deg)
    k = np.floor(phi / pitch_deg).astype(np.int64)
    k = np.minimum(k, n - 1)
    f = phi - k * pitch_deg
    pres = present.astype(float)
    cur = (
        pres[k]
        * smooth_step(f, speed_deg_s, rise_s)
        * smooth_step(width_deg - f, speed_deg_s, rise_s)
    )
    nxt = pres[(k + 1) % n] * smooth_step(f - pitch_deg, speed_deg_s, rise_s)
    prv = pres[(k - 1) % n] * smooth_step(width_deg - pitch_deg - f, speed_deg_s, rise_s)
    # a single pulse (n = 1) is its own neighbour: the three terms then cover one period
    return cur + nxt + prv


def speed_rpm(motion: CrankMotion, t_s: NDArray) -> NDArray:
    """Instantaneous crank speed in rev/min.

    Parameters
    ----------
    motion : CrankMotion
        The crank motion.
    t_s : ndarray
        Times, s.

    Returns
    -------
    ndarray
        Speed, rpm.
    """
    return motion.speed_deg_s(t_s) / 6.0
