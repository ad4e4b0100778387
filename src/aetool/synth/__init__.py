"""Bench simulator: realistic single-cylinder diesel AE bench recordings with ground truth.

``synthesize`` simulates the QCH1125 test engine of Li et al. (2017): crank kinematics with
in-cycle speed fluctuation, a 60-2 (or N-ppr + TDC) wheel pickup, cam marker, cylinder
pressure, analog speed, and a 1 MHz AE channel with noise floor, mains hum, slap ringing,
friction AE, clipping bursts and AE bursts at known crank angles. ``write_recording`` writes
it in any writable acquisition format with its channel map and ground truth beside it.
"""

from aetool.synth.config import DEFAULT_EVENTS, EventSpec, SynthConfig
from aetool.synth.core import SynthResult, channel_map_toml, synthesize
from aetool.synth.engine import _cylinder_pressure_bar
from aetool.synth.write import write_recording

__all__ = [
    "DEFAULT_EVENTS",
    "EventSpec",
    "SynthConfig",
    "SynthResult",
    "_cylinder_pressure_bar",
    "channel_map_toml",
    "synthesize",
    "write_recording",
]
