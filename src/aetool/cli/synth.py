"""``aetool synth -o FILE --format NAME``: a simulated bench recording with its ground truth."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from aetool.cli._common import add_json_flag, print_json

#: above this many bytes of samples the channels are generated into memory maps on disk
_RAM_LIMIT_BYTES = 256 * 1024**2


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``aetool synth`` and its options.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The top-level parser's subcommand collection.
    """
    p = sub.add_parser(
        "synth",
        help="simulate a bench recording with known ground truth",
        description="Simulate a QCH1125 bench recording (AE, crank wheel, cam, pressure, speed) "
        "and write it with its channel map (<stem>.channels.toml) and ground truth "
        "(<stem>.truth.json) beside it.",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="FILE",
        help="recording to write (its folder must exist)",
    )
    p.add_argument(
        "--format",
        metavar="NAME",
        help="csv, binary, wav, mat, tdms, mdf or vallen (default: from the file's extension)",
    )
    p.add_argument(
        "--rpm", type=float, default=1800.0, help="mean engine speed, rpm, 100-4000 (default 1800)"
    )
    p.add_argument(
        "--torque", type=float, default=40.0, help="brake torque, N·m, 0-58.5 (default 40)"
    )
    p.add_argument(
        "--cycles", type=int, default=6, help="complete 720° cycles to record (default 6)"
    )
    p.add_argument(
        "--fs", type=float, default=1e6, help="AE sample rate, Hz, 2e5-2e7 (default 1e6)"
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="random seed; the same seed gives the same recording (default 0)",
    )
    p.add_argument(
        "--teeth",
        type=int,
        default=60,
        help="tooth positions on the wheel, missing ones included (default 60)",
    )
    p.add_argument(
        "--missing",
        type=int,
        default=2,
        help="missing teeth forming the gap (default 2; 0 = N-ppr encoder plus a TDC marker channel)",
    )
    p.add_argument(
        "--tdc-offset",
        type=float,
        default=None,
        metavar="DEG",
        help="crank ° from the first tooth after the gap to TDC (default 86.5)",
    )
    p.add_argument(
        "--start-angle",
        type=float,
        default=None,
        metavar="DEG",
        help="crank angle at t = 0 in the 0–720° cycle, deg (default: drawn from --seed)",
    )
    p.add_argument(
        "--ramp",
        type=float,
        default=0.0,
        metavar="RPM_PER_S",
        help="linear run-up (>0) or run-down (<0) of the speed, rpm/s (default 0)",
    )
    g = p.add_argument_group("recording impairments (each one recorded in the truth file)")
    g.add_argument(
        "--no-ae", action="store_true", help="no AE channel (encoder + pressure bench run)"
    )
    g.add_argument(
        "--encoder-sensor",
        choices=("hall", "vr"),
        default="hall",
        help="hall: 0…high V pulses; vr: variable-reluctance, bipolar, amplitude ∝ speed "
        "(default hall)",
    )
    g.add_argument(
        "--encoder-high",
        type=float,
        default=None,
        metavar="V",
        help="tooth amplitude, V (default 5)",
    )
    g.add_argument(
        "--tooth-modulation",
        type=float,
        default=0.0,
        metavar="M",
        help="relative tooth-amplitude modulation along the revolution (default 0; 0.1 = ±10 %%)",
    )
    g.add_argument(
        "--weak-tooth",
        type=int,
        default=None,
        metavar="K",
        help="a weak tooth every revolution, K teeth after the gap (0 = first after it; "
        "default: none)",
    )
    g.add_argument(
        "--weak-tooth-amplitude",
        type=float,
        default=0.3,
        metavar="FRAC",
        help="weak tooth's amplitude relative to the others (default 0.3)",
    )
    g.add_argument(
        "--glitches-per-rev",
        type=float,
        default=0.0,
        metavar="N",
        help="narrow glitch pulses on the encoder line per revolution (default 0)",
    )
    g.add_argument(
        "--encoder-noise",
        type=float,
        default=None,
        metavar="V",
        help="RMS noise on the encoder line, V (default 0.02)",
    )
    g.add_argument(
        "--encoder-hum",
        type=float,
        default=0.0,
        metavar="V",
        help="mains hum on the encoder line, V (default 0)",
    )
    g.add_argument(
        "--encoder-inverted",
        action="store_true",
        help="reversed pickup polarity (teeth low, gap high)",
    )
    g.add_argument(
        "--pressure-v-per-bar",
        type=float,
        default=None,
        metavar="GAIN",
        help="record the pressure as a sensor voltage with this gain, V/bar (default: "
        "the pressure in bar)",
    )
    g.add_argument(
        "--pressure-offset-v",
        type=float,
        default=0.0,
        metavar="V",
        help="offset of that voltage (unknown to the channel map), V (default 0)",
    )
    add_json_flag(p)
    p.set_defaults(run=run)


def _format_for(path: Path, fmt: str | None) -> str:
    from aetool.errors import InputError
    from aetool.formats.registry import format_names, get_reader

    if fmt is not None:
        return fmt
    suffix = path.suffix.lower()
    for name in format_names():
        try:
            reader = get_reader(name)
        except InputError:
            continue
        if reader.writable and suffix in reader.extensions:
            return name
    raise InputError(f"{path}: cannot tell the format from the extension {suffix!r}; use --format")


def run(args: argparse.Namespace) -> int:
    """Simulate the recording and write it with its channel map and ground truth.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``aetool synth``.

    Returns
    -------
    int
        0 (bad options raise :class:`aetool.errors.InputError`, exit 2).
    """
    from aetool.errors import InputError
    from aetool.formats.registry import get_reader
    from aetool.synth import SynthConfig, synthesize, write_recording

    out = Path(args.output)
    fmt = _format_for(out, args.format)
    reader = get_reader(fmt)
    if not reader.writable:
        raise InputError(f"--format {fmt}: this format cannot be written")
    if not out.parent.is_dir():
        raise InputError(f"{out.parent}: output folder does not exist")
    fields = dict(
        rpm=args.rpm,
        torque_Nm=args.torque,
        cycles=args.cycles,
        fs_hz=args.fs,
        seed=args.seed,
        wheel_teeth=args.teeth,
        wheel_missing=args.missing,
        start_angle_deg=args.start_angle,
        ramp_rpm_per_s=args.ramp,
    )
    if args.tdc_offset is not None:
        fields["tdc_offset_deg"] = args.tdc_offset
    fields.update(
        ae=not args.no_ae,
        encoder_sensor=args.encoder_sensor,
        tooth_amplitude_modulation=args.tooth_modulation,
        weak_tooth=args.weak_tooth,
        weak_tooth_amplitude=args.weak_tooth_amplitude,
        encoder_glitches_per_rev=args.glitches_per_rev,
        encoder_hum_V=args.encoder_hum,
        encoder_inverted=args.encoder_inverted,
        pressure_V_per_bar=args.pressure_v_per_bar,
        pressure_offset_V=args.pressure_offset_v,
    )
    if args.encoder_high is not None:
        fields["encoder_high_V"] = args.encoder_high
    if args.encoder_noise is not None:
        fields["encoder_noise_V"] = args.encoder_noise
    config = SynthConfig(**fields)
    approx_bytes = 2 * 5 * config.fs_hz * (config.cycles + 1) * 120.0 / config.rpm
    with tempfile.TemporaryDirectory(prefix=".aetool-synth-", dir=out.parent) as scratch:
        result = synthesize(
            config,
            single_rate=reader.single_rate,
            scratch_dir=Path(scratch) if approx_bytes > _RAM_LIMIT_BYTES else None,
            progress=True,
        )
        files = write_recording(result, out, fmt)
    recording = [f for f in files if not f.name.endswith((".channels.toml", ".truth.json"))]
    truth = next(f for f in files if f.name.endswith(".truth.json"))
    cmap = next(f for f in files if f.name.endswith(".channels.toml"))
    if args.json:
        print_json(
            {
                "files": [str(f) for f in recording],
                "truth": str(truth),
                "channel_map": str(cmap),
                "format": fmt,
                "rpm_mean": result.truth["rpm_mean"],
                "complete_cycles": len(result.truth["complete_cycles"]),
                "duration_s": result.truth["duration_s"],
                "events": [
                    {"name": e["name"], "nominal_deg": e["nominal_deg"], "mean_deg": e["mean_deg"]}
                    for e in result.truth["events"]
                ],
            }
        )
    else:
        print(
            f"{', '.join(str(f) for f in recording)}: {fmt}, {result.truth['duration_s']:.3f} s, "
            f"{len(result.truth['complete_cycles'])} cycles; map {cmap}, truth {truth}"
        )
    return 0
