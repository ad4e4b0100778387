"""One crank wheel, one rule: the channel map (ingest), the decoder (process) and the bench
simulator accept the same wheels and refuse the same ones with the same message; the smallest
wheel the rule accepts really decodes."""

from __future__ import annotations

import numpy as np
import pytest

from aetool.channelmap import parse_channel_map
from aetool.errors import InputError
from aetool.signal.crank import CrankSettings
from aetool.signal.pipeline import parse_config
from aetool.synth import SynthConfig, synthesize, write_recording
from aetool.wheel import MIN_TEETH_PER_GAP, Wheel

GOOD = [(60, 2), (36, 1), (60, 57), (12, 9), (4, 1), (360, 0), (2, 0), (720, 0)]
BAD = [(60, 59), (60, 58), (12, 10), (3, 1), (60, 60), (60, -1), (1, 0), (8000, 2)]


def _verdicts(teeth: int, missing: int) -> dict[str, str]:
    """What each place says of a wheel: "ok", or its message from ``[crank]`` on."""
    toml = f"[crank]\nteeth = {teeth}\nmissing = {missing}\n"
    calls = {
        "channel map": lambda: parse_channel_map(toml),
        "pipeline config": lambda: parse_config(toml),
        "decoder": lambda: CrankSettings(teeth=teeth, missing=missing),
        "simulator": lambda: SynthConfig(wheel_teeth=teeth, wheel_missing=missing),
    }
    out = {}
    for where, call in calls.items():
        try:
            call()
        except InputError as exc:
            message = str(exc)
            assert "\n" not in message
            out[where] = message[message.index("[crank]") :]
        else:
            out[where] = "ok"
    return out


@pytest.mark.parametrize(("teeth", "missing"), GOOD)
def test_good_wheels_are_accepted_everywhere(teeth, missing):
    assert set(_verdicts(teeth, missing).values()) == {"ok"}


@pytest.mark.parametrize(("teeth", "missing"), BAD)
def test_bad_wheels_are_refused_everywhere_with_one_message(teeth, missing):
    said = _verdicts(teeth, missing)
    assert len(set(said.values())) == 1, said
    message = said["channel map"]
    assert message != "ok"
    key = "teeth" if teeth < 2 or teeth > 7200 else "missing"
    assert message.startswith(f"[crank] {key} = "), message


def test_the_message_says_what_decoding_needs():
    message = _verdicts(60, 59)["channel map"]
    assert message == (
        "[crank] missing = 59: a 60-59 wheel leaves 1 teeth between gaps, decoding needs ≥ 3; "
        "expected 1 ≤ missing ≤ 57, or 0 (a plain encoder with a 'tdc' marker)"
    )


def test_two_gap_wheels_count_per_gap():
    assert Wheel(teeth=36, missing=2, gaps=2).teeth_per_gap == 16
    with pytest.raises(
        InputError, match=r"\[crank\] missing = 16: a 36-16-16 wheel leaves 2 teeth"
    ):
        Wheel(teeth=36, missing=16, gaps=2)
    with pytest.raises(InputError, match=r"\[crank\] gaps = 2: teeth = 35 is not divisible"):
        parse_channel_map("[crank]\nteeth = 35\nmissing = 1\ngaps = 2\n")


def test_defaults_agree():
    ingest = parse_channel_map("").crank
    process = CrankSettings()
    synth = SynthConfig().wheel
    for key in ("teeth", "missing", "gaps", "cam_angle_deg", "edge", "phase", "threshold"):
        assert getattr(ingest, key) == getattr(process, key), key
    assert ingest.cam_angle_deg == process.cam_angle_deg == 180.0
    assert (synth.teeth, synth.missing) == (60, 2)
    assert isinstance(process, Wheel) and type(ingest) is Wheel


def test_simulated_map_loads_as_the_simulated_wheel():
    cfg = SynthConfig(wheel_teeth=36, wheel_missing=1, cam_edge_deg=300.0, tdc_offset_deg=20.0)
    res = synthesize(cfg, cycles=1)
    assert parse_channel_map(res.channel_map_text).crank == cfg.wheel


def test_the_smallest_accepted_wheel_decodes(tmp_path):
    from aetool.io import ingest
    from aetool.store import open_store

    missing = 12 - MIN_TEETH_PER_GAP  # a 12-9 wheel: 3 teeth between gaps
    res = synthesize(
        SynthConfig(wheel_teeth=12, wheel_missing=missing, cycles=4, seed=3, fs_hz=2e5, ae=False)
    )
    files = write_recording(res, tmp_path / "w12", "wav")
    store = tmp_path / "s.h5"
    ingest([files[0]], store, channel_map=files[1], rec_id="w")
    with open_store(store) as s:
        ca = s.recording("w").crank_angle()
    t = ca.knot_times_s
    assert np.max(np.abs(ca.knot_angles_deg - res.true_angle_deg(t))) < 0.1
    assert ca.n_cycles >= 3
