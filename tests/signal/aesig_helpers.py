"""Small synthetic bench recordings with a known crank angle θ(t), for the signal-path tests.

θ(t) is analytic: a mean speed, a firing ripple at the cycle frequency and an optional linear
run-up, so the ground truth is exact at every instant. Firing TDC is at 360° mod 720°.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aetool.recording import Channel, Recording


@dataclass
class Truth:
    rpm: float
    ripple_deg: float
    ramp_rpm_per_s: float
    theta0: float

    def theta(self, t: np.ndarray) -> np.ndarray:
        w = 6.0 * self.rpm  # deg/s
        return (
            self.theta0
            + w * t
            + self.ripple_deg * np.sin(2 * np.pi * w * t / 720.0)
            + 0.5 * 6.0 * self.ramp_rpm_per_s * t * t
        )

    def rpm_at(self, t: np.ndarray) -> np.ndarray:
        w = 6.0 * self.rpm
        dth = (
            w
            + self.ripple_deg * (2 * np.pi * w / 720.0) * np.cos(2 * np.pi * w * t / 720.0)
            + 6.0 * self.ramp_rpm_per_s * t
        )
        return dth / 6.0


def wheel_signal(
    theta: np.ndarray,
    teeth: int = 60,
    missing: int = 2,
    gaps: int = 1,
    tdc_offset_deg: float = 0.0,
    rise_frac: float = 0.3,
    low: float = 0.0,
    high: float = 5.0,
) -> np.ndarray:
    """Trapezoidal tooth signal whose rising edges cross the mid level exactly at the tooth
    angles. The reference tooth (first after the gap) has its rising edge at θ = −tdc_offset."""
    pitch = 360.0 / teeth
    w = np.mod(theta + tdc_offset_deg, 360.0) / pitch
    idx = np.floor(w + 0.25)
    s = w - idx  # in [-0.25, 0.75): 0 at the rising edge, 0.5 at the falling edge
    idx = np.mod(idx, teeth).astype(int)
    per = teeth // gaps
    present = np.mod(idx, per) < per - missing
    level = np.clip(0.5 + np.minimum(s, 0.5 - s) / rise_frac, 0.0, 1.0)
    level = np.where(present, level, 0.0)
    return low + (high - low) * level


def pressure_bar(theta: np.ndarray) -> np.ndarray:
    phi = np.mod(theta, 720.0)
    return (
        1.0
        + 60.0 * np.exp(-(((phi - 365.0) / 25.0) ** 2))
        + 4.0 * np.exp(-(((phi - 720.0) / 30.0) ** 2))
        + 4.0 * np.exp(-((phi / 30.0) ** 2))
    )


def ae_signal(
    t: np.ndarray,
    theta: np.ndarray,
    fs: float,
    events: list[tuple[float, float]],
    noise: float = 0.01,
    carrier_hz: float = 250e3,
    width_deg: float = 0.8,
    jitter_deg: float = 0.2,
    seed: int = 1,
) -> np.ndarray:
    """White noise plus AE bursts (Gaussian envelope, ``carrier_hz``) at ``(angle_deg,
    amplitude)`` in every cycle, each cycle's burst jittered by ``jitter_deg`` (rms)."""
    rng = np.random.default_rng(seed)
    x = noise * rng.standard_normal(t.size)
    cyc = np.floor(theta / 720.0)
    n_cyc = int(cyc.max() - cyc.min()) + 1
    phi = theta - 720.0 * cyc
    for angle, amp in events:
        jit = jitter_deg * rng.standard_normal(n_cyc)
        centre = angle + jit[(cyc - cyc.min()).astype(int)]
        env = np.exp(-0.5 * ((phi - centre) / width_deg) ** 2)
        x += amp * env * np.sin(2 * np.pi * carrier_hz * t)
    return x


def make_recording(
    rpm: float = 1800.0,
    cycles: float = 6.2,
    fs: float = 1e6,
    teeth: int = 60,
    missing: int = 2,
    gaps: int = 1,
    tdc_offset_deg: float = 12.0,
    ripple_deg: float = 1.5,
    ramp: float = 0.0,
    theta0: float = 137.0,
    phase: str = "pressure",
    events: tuple = ((361.0, 0.5), (380.0, 0.15)),
    ae: bool = True,
    encoder_noise: float = 0.02,
    fs_pressure: float = 50e3,
    seed: int = 0,
    ae_int16: bool = False,
    ae_noise: float = 0.01,
    extra_channels: dict | None = None,
    encoder: bool = True,
    crank_extra: dict | None = None,
) -> tuple[Recording, Truth]:
    """A multi-rate in-memory recording (encoder and AE at ``fs``, pressure at ``fs_pressure``)."""
    truth = Truth(rpm=rpm, ripple_deg=ripple_deg, ramp_rpm_per_s=ramp, theta0=theta0)
    duration = cycles * 120.0 / rpm
    n = int(duration * fs)
    t = np.arange(n) / fs
    theta = truth.theta(t)
    rng = np.random.default_rng(seed)
    channels: dict[str, Channel] = {}
    if encoder:
        enc = wheel_signal(
            theta, teeth, missing, gaps, tdc_offset_deg
        ) + encoder_noise * rng.standard_normal(n)
        channels["Encoder"] = Channel("Encoder", "encoder", enc, fs, "V")
    if ae:
        x = ae_signal(t, theta, fs, list(events), noise=ae_noise, seed=seed + 1)
        if ae_int16:
            scale = 1.0 / 32767 * 0.5
            raw = np.clip(np.round(x / scale), -32768, 32767).astype(np.int16)
            channels["AE"] = Channel("AE", "ae", raw, fs, "V", scale=scale)
        else:
            channels["AE"] = Channel("AE", "ae", x, fs, "V")
    tp = np.arange(int(duration * fs_pressure)) / fs_pressure
    channels["Pressure"] = Channel(
        "Pressure", "pressure", pressure_bar(truth.theta(tp)), fs_pressure, "bar"
    )
    for name, ch in (extra_channels or {}).items():
        channels[name] = ch
    crank = {
        "teeth": teeth,
        "missing": missing,
        "tdc_offset_deg": tdc_offset_deg,
        "edge": "rising",
        "phase": phase,
        "threshold": "auto",
        **(crank_extra or {}),
    }
    rec = Recording(id="synthetic", channels=channels, crank=crank, rpm=rpm, torque_Nm=40.0)
    return rec, truth


def write_store(path: Path, recordings) -> Path:
    """Write in-memory recordings into an aetool store (in the default layout for a new one)."""
    from aetool.store import transaction

    with transaction(path) as writer:
        for rec in recordings:
            need = sum(np.asarray(ch.data).nbytes for ch in rec.channels.values())
            g = writer.new_recording(rec.id, need_bytes=need)  # the writer decides where it goes
            g.attrs["crank"] = json.dumps(dict(rec.crank))
            if rec.rpm is not None:
                g.attrs["rpm"] = rec.rpm
            g.attrs["format"] = "memory"
            chans = g.create_group("channels")
            for ch in rec.channels.values():
                ds = chans.create_dataset(ch.name, data=np.asarray(ch.data))
                ds.attrs.update(
                    {
                        "role": ch.role,
                        "fs_hz": ch.fs_hz,
                        "unit": ch.unit,
                        "scale": ch.scale,
                        "offset": ch.offset,
                        "t0_s": ch.t0_s,
                    }
                )
    return path
