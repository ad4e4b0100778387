"""The crank wheel: one settings class and one rule for which wheels can be decoded.

The same :class:`Wheel` is the channel map's ``[crank]`` table (ingest), the wheel part of the
decoder's settings (:class:`aetool.signal.crank.CrankSettings`, process) and the wheel the
bench simulator draws (:class:`aetool.synth.SynthConfig`): a wheel one accepts, all accept,
and one they refuse, all refuse with the same message.

The rule. ``teeth`` tooth positions per revolution, the missing ones included, in ``gaps``
equal segments (1, or 2 for 36-2-2 style wheels), each ending in ``missing`` consecutive
missing teeth. ``missing = 0`` is a plain N-ppr encoder (with a once-per-revolution ``tdc``
marker channel). A toothed wheel must leave at least :data:`MIN_TEETH_PER_GAP` teeth between
two gaps: the decoder tells the gap from the teeth by the ratio of each period to the median
of its 9 neighbours, which is a tooth period only while fewer than half of any 9 consecutive
periods are gaps, i.e. with 3 or more teeth (3 periods) per gap. A 60-2 wheel leaves 58, a
36-1 35, a 36-2-2 16; a 60-59 wheel (1 tooth) cannot be decoded.
"""

from __future__ import annotations

from dataclasses import dataclass

from aetool.config import Key, check_keys

#: fewest teeth a toothed wheel must keep between two gaps for the decoder to find the gaps
MIN_TEETH_PER_GAP = 3

#: the ``[crank]`` keys of a wheel, with their types, ranges and defaults
WHEEL_KEYS: tuple[Key, ...] = (
    Key("teeth", "integer", 60, lo=2, hi=7200),
    Key("missing", "integer", 2, lo=0),
    Key("gaps", "integer", 1, lo=1, hi=2, expected="1 or 2 gaps per revolution"),
    Key("tdc_offset_deg", "number", None, lo=-360.0, hi=360.0, lo_open=True, hi_open=True),
    Key("edge", "string", "rising", choices=("rising", "falling")),
    Key("phase", "string", "pressure", choices=("pressure", "cam", "none")),
    Key("threshold", "number_or_string", "auto", choices=("auto",)),
    Key(
        "hysteresis",
        "number",
        None,
        lo=0.0,
        hi=0.5,
        lo_open=True,
        hi_open=True,
        expected="0 < h < 0.5 (fraction of the swing)",
    ),
    Key("min_pulse_deg", "number", None, lo=0.0),
    Key("cam_angle_deg", "number", 180.0, lo=0.0, hi=720.0, hi_open=True),
)


def wheel_name(teeth: int, missing: int, gaps: int = 1) -> str:
    """The usual name of a wheel.

    Parameters
    ----------
    teeth : int
        Tooth positions per revolution, the missing ones included.
    missing : int
        Missing teeth per gap; 0 for a plain encoder.
    gaps : int
        Gaps per revolution.

    Returns
    -------
    str
        ``"60-2"``, ``"36-2-2"`` or ``"360-ppr encoder"``.
    """
    if missing == 0:
        return f"{teeth}-ppr encoder"
    return f"{teeth}-{missing}" + f"-{missing}" * (gaps - 1)


@dataclass(frozen=True)
class Wheel:
    """The crank wheel and how its edges and phase are read (the ``[crank]`` table,
    ``acquisition_formats/CHANNEL_MAP.md``).

    Attributes
    ----------
    teeth : int
        Tooth positions per revolution, the missing ones included (2–7200).
    missing : int
        Consecutive missing teeth per gap (60-2 → 2); 0: a plain N-ppr encoder, which needs a
        ``tdc`` marker channel.
    gaps : int
        Gaps per revolution: 1 (60-2, 36-1) or 2 (36-2-2 style; ``teeth`` and ``missing`` then
        per revolution and per gap).
    tdc_offset_deg : float or None
        Crank degrees from the reference edge (first tooth after the gap, or the TDC marker)
        to TDC, in (−360, 360) deg; ``None``: not given (0° with a warning when decoding).
    edge : str
        ``"rising"`` or ``"falling"``: the edge that marks a tooth.
    phase : str
        How 0° is told from 360°: ``"pressure"``, ``"cam"`` or ``"none"``.
    threshold : float or str
        Timing level in the encoder's unit, or ``"auto"`` (follows the signal's envelope).
    hysteresis : float or None
        Half-width of the Schmitt band as a fraction of the swing, 0 < h < 0.5; ``None``: the
        decoder's default.
    min_pulse_deg : float or None
        Pulses narrower than this are glitches, crank deg, below half a pitch; ``None``: a
        fifth of the pitch.
    cam_angle_deg : float
        Crank angle (0–720°, combustion TDC at 360°) of the cam marker's rising edge, for
        ``phase = "cam"``; the default 180° says "somewhere in the revolution 0–360°".
    """

    teeth: int = 60
    missing: int = 2
    gaps: int = 1
    tdc_offset_deg: float | None = None
    edge: str = "rising"
    phase: str = "pressure"
    threshold: float | str = "auto"
    hysteresis: float | None = None
    min_pulse_deg: float | None = None
    cam_angle_deg: float = 180.0

    def __post_init__(self) -> None:
        check_keys(self, "crank", WHEEL_KEYS)
        teeth, missing, gaps = self.teeth, self.missing, self.gaps
        if teeth % gaps:
            raise self._bad("gaps", gaps, f"teeth = {teeth} is not divisible by the number of gaps")
        per_gap = teeth // gaps
        if missing == 0 and gaps != 1:
            raise self._bad(
                "gaps", gaps, "a plain encoder (missing = 0) has no gaps; expected gaps = 1"
            )
        if missing > 0 and per_gap - missing < MIN_TEETH_PER_GAP:
            most = per_gap - MIN_TEETH_PER_GAP
            allowed = f"1 ≤ missing ≤ {most}, or 0" if most >= 1 else "0"
            raise self._bad(
                "missing",
                missing,
                f"a {wheel_name(teeth, missing, gaps)} wheel leaves {per_gap - missing} teeth between gaps, "
                f"decoding needs ≥ {MIN_TEETH_PER_GAP}; expected {allowed} (a plain encoder with a 'tdc' marker)",
            )
        half_pitch = 180.0 / teeth
        if self.min_pulse_deg is not None and not self.min_pulse_deg < half_pitch:
            raise self._bad(
                "min_pulse_deg",
                self.min_pulse_deg,
                f"expected 0 ≤ width < half a pitch ({half_pitch:g} deg)",
            )

    @staticmethod
    def _bad(key: str, value: object, why: str) -> Exception:
        from aetool.config import setting_error

        return setting_error("", "crank", key, value, why)

    @property
    def name(self) -> str:
        """The wheel's usual name (``"60-2"``)."""
        return wheel_name(self.teeth, self.missing, self.gaps)

    @property
    def pitch_deg(self) -> float:
        """Angle between two tooth positions, deg."""
        return 360.0 / self.teeth

    @property
    def teeth_per_gap(self) -> int:
        """Teeth present between two gaps (all teeth for a plain encoder)."""
        return self.teeth // self.gaps - self.missing

    @property
    def offset_deg(self) -> float:
        """``tdc_offset_deg``, 0 when not given, deg."""
        return 0.0 if self.tdc_offset_deg is None else float(self.tdc_offset_deg)


__all__ = ["MIN_TEETH_PER_GAP", "WHEEL_KEYS", "Wheel", "wheel_name"]
