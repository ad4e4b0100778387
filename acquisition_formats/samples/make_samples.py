"""Regenerate the bundled bench-simulator samples (deterministic: fixed seeds and start angle).

    python acquisition_formats/samples/make_samples.py

Writes ``qch1125_<rpm>rpm_<torque>Nm.wav`` for the four operating points of Li et al. (2017)
— 1000/1800 rpm × 10/40 Nm — each with ``.channels.toml`` and ``.truth.json`` beside it.
WAV needs only aetool's core dependencies, so the demo runs on a fresh install. Each file holds
4 complete cycles (plus 120° before and 30° after) of AE at 1 MHz, the 60-2 wheel, cam marker,
cylinder pressure and speed, all int16: about 16 MB for the four.
"""

from __future__ import annotations

import sys
from pathlib import Path

from aetool.synth import SynthConfig, synthesize, write_recording

HERE = Path(__file__).resolve().parent
POINTS = [(1000, 10), (1000, 40), (1800, 10), (1800, 40)]


def main() -> int:
    for i, (rpm, torque) in enumerate(POINTS):
        config = SynthConfig(rpm=float(rpm), torque_Nm=float(torque), cycles=4, seed=1125 + i,
                             start_angle_deg=600.0, tail_deg=30.0)
        result = synthesize(config, single_rate=True)
        files = write_recording(result, HERE / f"qch1125_{rpm}rpm_{torque}Nm.wav", "wav")
        size = sum(f.stat().st_size for f in files)
        print(f"{files[0].name}: {result.truth['duration_s']:.3f} s, {size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
