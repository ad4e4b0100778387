"""Parameters of the bench simulator: one frozen dataclass per thing simulated.

Every field carries its unit in the docstring; ``__post_init__`` raises
:class:`aetool.errors.InputError` naming the field, the value and the unit.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from aetool.config import Key, check_keys, setting_error
from aetool.errors import InputError
from aetool.wheel import Wheel

#: reference operating point at which event and slap amplitudes are specified
REFERENCE_RPM = 1800.0
REFERENCE_TORQUE_NM = 40.0


def _n(name: str, lo: float | None = None, hi: float | None = None, **kw: Any) -> Key:
    """A number setting of the simulator, kept in the unit of its name."""
    return Key(name, "number", lo=lo, hi=hi, convert=False, **kw)


def _i(name: str, lo: int, hi: int | None = None) -> Key:
    return Key(name, "integer", lo=lo, hi=hi)


#: the settings of an event, checked as the ``[event <name>]`` table
EVENT_KEYS: tuple[Key, ...] = (
    Key("name", "string"),
    _n("angle_deg", 0.0, 720.0, hi_open=True),
    _n("amplitude_V", 0.0),
    _n("rise_s", 0.0, lo_open=True),
    _n("decay_s", 0.0, lo_open=True),
    _n("jitter_deg", 0.0, 10.0),
    _n("amplitude_jitter", 0.0, 1.0, hi_open=True),
    Key("scaling", "string", choices=("none", "pressure", "pressure_speed")),
)


@dataclass(frozen=True)
class EventSpec:
    """An AE burst that recurs once per cycle at a crank angle.

    Attributes
    ----------
    name : str
        Label in the ground truth (``"contact"``, ``"asperity"``).
    angle_deg : float
        Nominal crank angle of the envelope peak, ° in the 0–720 cycle (combustion TDC = 360°).
    amplitude_V : float
        Envelope peak at the reference operating point (1800 rpm, 40 Nm), V.
    rise_s, decay_s : float
        Time constants of the double-exponential envelope ``exp(−τ/τd) − exp(−τ/τr)``, s.
    jitter_deg : float
        Standard deviation of the per-cycle angle about ``angle_deg``, °.
    amplitude_jitter : float
        Relative standard deviation of the per-cycle amplitude, −.
    scaling : str
        How the amplitude follows the operating point: ``"none"``; ``"pressure"`` (∝ cylinder
        pressure at the event angle, the ring's normal load); ``"pressure_speed"`` (∝ pressure ×
        mean piston speed: AE energy of asperity friction grows with load and sliding speed,
        Li et al. 2017 §4.3 and their refs. [26, 27]).
    """

    name: str
    angle_deg: float
    amplitude_V: float
    rise_s: float = 60e-6
    decay_s: float = 250e-6
    jitter_deg: float = 0.3
    amplitude_jitter: float = 0.15
    scaling: str = "none"

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name):
            raise setting_error("", "synth", "event name", self.name, "expected a name")
        table = f"synth event {self.name!r}"
        check_keys(self, table, EVENT_KEYS)
        if not self.decay_s > self.rise_s:
            raise setting_error(
                "", table, "decay_s", self.decay_s, f"expected > rise_s = {self.rise_s} s"
            )


#: the two events of Li et al. (2017) Fig. 19: the strong AE peak at combustion TDC and the
#: minor asperity-friction peak in 375–385°
DEFAULT_EVENTS: tuple[EventSpec, ...] = (
    EventSpec(
        "contact", 361.0, 0.40, rise_s=30e-6, decay_s=200e-6, jitter_deg=0.2, scaling="pressure"
    ),
    EventSpec(
        "asperity",
        380.0,
        0.15,
        rise_s=20e-6,
        decay_s=120e-6,
        jitter_deg=0.3,
        scaling="pressure_speed",
    ),
)


#: the settings of a simulated recording (the wheel's are :data:`aetool.wheel.WHEEL_KEYS`)
SYNTH_KEYS: tuple[Key, ...] = (
    _n("rpm", 100.0, 4000.0),
    _n("torque_Nm", 0.0, 58.5),
    _i("cycles", 1, 100_000),
    _n("fs_hz", 2e5, 2e7),
    _i("seed", 0),
    _n("tooth_duty", 0.1, 0.9, expected="0.1–0.9 (fraction of a pitch)"),
    _n("cam_width_deg", 1.0, 360.0),
    Key("start_angle_deg", "number", None, lo=0.0, hi=720.0, hi_open=True),
    _n("tail_deg", 0.0, 720.0),
    Key("speed_fluctuation", "number", None, lo=0.0, hi=0.2),
    _n("flywheel_inertia_kgm2", 0.05, lo_open=True),
    _n("ramp_rpm_per_s", -5000.0, 5000.0, unit="rpm"),
    _n("piston_mass_kg", 0.1, 20.0),
    _n("noise_white_V", 0.0),
    _n("noise_pink_V", 0.0),
    _n("mains_hz", 0.0, 1000.0),
    _n("mains_V", 0.0),
    _n("slap_V", 0.0),
    Key("slap_modes_hz", "numbers", lo=10.0),
    _n("slap_damping", 0.001, 0.5),
    _n("friction_V", 0.0),
    _n("adc_full_scale_V", 0.0, lo_open=True),
    _i("overrange_bursts", 0, 1000),
    _n("overrange_V", 0.0),
    _n("encoder_high_V", 0.1, 12.0),
    _n("encoder_noise_V", 0.0),
    _n("encoder_rise_s", 0.0, 1e-3, lo_open=True),
    _n("encoder_spikes_per_s", 0.0, unit="-"),
    _n("pressure_noise_bar", 0.0),
    _n("speed_tau_s", 0.0, 1.0, lo_open=True),
    _n("speed_noise_rpm", 0.0),
    _n("pressure_fs_hz", 100.0),
    _n("speed_fs_hz", 100.0),
    Key("ae", "boolean"),
    Key("encoder_sensor", "string", choices=("hall", "vr")),
    _n("tooth_amplitude_modulation", 0.0, 0.5, hi_open=True),
    Key("weak_tooth", "integer", None, lo=0),
    _n("weak_tooth_amplitude", 0.0, 1.0),
    _n("encoder_glitches_per_rev", 0.0, 100.0),
    _n("encoder_glitch_width_s", 0.0, 1e-3, lo_open=True),
    _n("encoder_hum_V", 0.0, 5.0),
    Key("encoder_inverted", "boolean"),
    Key("pressure_V_per_bar", "number", None, lo=0.001, hi=10.0, convert=False, unit="-"),
    _n("pressure_offset_V", -10.0, 10.0),
)
#: simulator field → ``[crank]`` key of the wheel it draws
WHEEL_FIELDS = {
    "wheel_teeth": "teeth",
    "wheel_missing": "missing",
    "tdc_offset_deg": "tdc_offset_deg",
    "cam_edge_deg": "cam_angle_deg",
}


@dataclass(frozen=True)
class SynthConfig:
    """Everything that defines a simulated bench recording.

    Attributes
    ----------
    rpm : float
        Mean engine speed at the start of the recording, rev/min (100–4000).
    torque_Nm : float
        Brake torque, N·m (0–58.5, the QCH1125's rated torque).
    cycles : int
        Complete 0–720° cycles in the recording (1–100000). The recording starts at
        ``start_angle_deg`` inside cycle 0 and ends ``tail_deg`` after the last complete cycle.
    fs_hz : float
        AE and encoder sample rate, Hz (≥ 200 kHz; AE content reaches 400 kHz, so 1 MHz is
        the realistic choice).
    seed : int
        Seed of every random draw (noise, jitter, start angle), ≥ 0.
    wheel_teeth, wheel_missing : int
        Tooth positions on the crank wheel and missing teeth forming the gap (60-2). With
        ``wheel_missing = 0`` the wheel is an N-ppr encoder and a TDC marker channel is added.
    tdc_offset_deg : float
        Crank degrees from the rising edge of the first tooth after the gap (or of the TDC
        marker) to TDC, °, in [0, 360).
    tooth_duty : float
        Fraction of a tooth pitch the pickup output is high, −.
    cam_edge_deg : float
        Crank angle of the cam marker's rising edge, ° in the 0–720 cycle (once per cycle).
    cam_width_deg : float
        Width of the cam pulse, crank °.
    start_angle_deg : float or None
        Crank angle at t = 0, ° in [0, 720); ``None`` draws it at random (mid-cycle start).
    tail_deg : float
        Crank angle recorded after the last complete cycle, °.
    speed_fluctuation : float or None
        Relative half peak-to-peak in-cycle speed fluctuation, −. ``None``: from the gas and
        inertia torques acting on ``flywheel_inertia_kgm2``; a number rescales that shape.
    flywheel_inertia_kgm2 : float
        Rotating inertia of crankshaft and flywheel, kg·m².
    ramp_rpm_per_s : float
        Linear run-up (> 0) or run-down (< 0) of the mean speed, rpm/s.
    piston_mass_kg : float
        Reciprocating mass of the piston assembly (inertia and side thrust), kg.
    events : tuple of EventSpec
        AE bursts recurring once per cycle.
    noise_white_V, noise_pink_V : float
        RMS of the white and the 1/f part of the AE noise floor, V.
    mains_hz : float
        Mains frequency (hum at it and its odd harmonics), Hz; 0 disables.
    mains_V : float
        Amplitude of the hum's fundamental, V.
    slap_V : float
        Peak of the strongest slap ringing at 1800 rpm / 40 Nm, V (scales with the rate of
        change of the side thrust at each sign change).
    slap_modes_hz : tuple of float
        Liner modes the slaps ring (Li et al. 2017 §2: first four modes 929–3129 Hz), Hz.
    slap_damping : float
        Modal damping ratio of the liner modes, −.
    friction_V : float
        RMS of the continuous friction AE at 10 m/s piston speed, V (∝ |piston speed|).
    adc_full_scale_V : float
        AE ADC range ±full scale, V; samples beyond it clip at the int16 limits.
    overrange_bursts : int
        Number of spurious over-range bursts (e.g. a knock on the block) that clip the ADC.
    overrange_V : float
        Peak of those bursts, V (above ``adc_full_scale_V``).
    encoder_high_V, encoder_noise_V, encoder_rise_s : float
        Pickup output high level (V), its noise RMS (V) and 10–90 % edge rise time (s).
    encoder_spikes_per_s : float
        Rate of single-sample spikes (contact bounce, EMI) on the encoder line, 1/s.
    pressure_noise_bar : float
        RMS noise of the cylinder-pressure channel, bar.
    speed_tau_s : float
        Time constant of the analog speed channel's first-order low-pass, s.
    speed_noise_rpm : float
        RMS noise of the analog speed channel, rpm.
    pressure_fs_hz, speed_fs_hz : float
        Rates of the pressure and speed channels for formats that carry several rates, Hz
        (single-rate formats get every channel at ``fs_hz``).
    ae : bool
        Record an AE channel; ``False`` gives an encoder + pressure recording without AE.
    encoder_sensor : str
        ``"hall"``: a unipolar 0…``encoder_high_V`` pulse train; ``"vr"``: a variable-reluctance
        pickup, bipolar about 0 V (zero crossings at the tooth edges) with an amplitude
        ``encoder_high_V · ω/ω_ref`` growing with the instantaneous speed (ω_ref at ``rpm``).
    tooth_amplitude_modulation : float
        Relative amplitude modulation of the teeth along the revolution (wheel run-out, sensor
        gap), ``1 + m sin(θ_wheel)``, −; 0.1 gives 3.3–4.1 V at 3.7 V nominal.
    weak_tooth : int or None
        Index of a weak tooth counted from the first tooth after the gap (0), the same wheel
        position every revolution; ``None``: none.
    weak_tooth_amplitude : float
        Amplitude of the weak tooth relative to the others, −.
    encoder_glitches_per_rev : float
        Mean rate of narrow glitch pulses (EMI) on the encoder line per revolution, anywhere
        on the wheel (the gap included), 1/rev.
    encoder_glitch_width_s : float
        Width of a glitch pulse, s.
    encoder_hum_V : float
        Amplitude of mains hum (``mains_hz``) added to the encoder line, V.
    encoder_inverted : bool
        The pickup reads low on a tooth and high in the gap (reversed polarity).
    pressure_V_per_bar : float or None
        Pressure recorded as a sensor voltage ``pressure_offset_V + gain · p`` (p absolute,
        bar) with this gain, V/bar; ``None``: recorded in bar.
    pressure_offset_V : float
        Offset of that voltage (a charge amplifier's drift, unknown to the channel map), V.
    """

    rpm: float = 1800.0
    torque_Nm: float = 40.0
    cycles: int = 6
    fs_hz: float = 1e6
    seed: int = 0
    wheel_teeth: int = 60
    wheel_missing: int = 2
    tdc_offset_deg: float = 86.5
    tooth_duty: float = 0.5
    cam_edge_deg: float = 330.0
    cam_width_deg: float = 20.0
    start_angle_deg: float | None = None
    tail_deg: float = 30.0
    speed_fluctuation: float | None = None
    flywheel_inertia_kgm2: float = 1.5
    ramp_rpm_per_s: float = 0.0
    piston_mass_kg: float = 2.2
    events: tuple[EventSpec, ...] = DEFAULT_EVENTS
    noise_white_V: float = 0.004
    noise_pink_V: float = 0.003
    mains_hz: float = 50.0
    mains_V: float = 0.010
    slap_V: float = 0.25
    slap_modes_hz: tuple[float, ...] = (929.0, 1229.0, 2210.0, 3129.0)
    slap_damping: float = 0.02
    friction_V: float = 0.012
    adc_full_scale_V: float = 1.0
    overrange_bursts: int = 2
    overrange_V: float = 1.6
    encoder_high_V: float = 5.0
    encoder_noise_V: float = 0.02
    encoder_rise_s: float = 5e-6
    encoder_spikes_per_s: float = 0.0
    pressure_noise_bar: float = 0.05
    speed_tau_s: float = 0.002
    speed_noise_rpm: float = 1.0
    pressure_fs_hz: float = 100e3
    speed_fs_hz: float = 10e3
    ae: bool = True
    encoder_sensor: str = "hall"
    tooth_amplitude_modulation: float = 0.0
    weak_tooth: int | None = None
    weak_tooth_amplitude: float = 0.3
    encoder_glitches_per_rev: float = 0.0
    encoder_glitch_width_s: float = 15e-6
    encoder_hum_V: float = 0.0
    encoder_inverted: bool = False
    pressure_V_per_bar: float | None = None
    pressure_offset_V: float = 0.0

    def __post_init__(self) -> None:
        check_keys(self, "synth", SYNTH_KEYS)
        for key in ("tdc_offset_deg", "cam_edge_deg"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and not isinstance(value, bool)):
                raise setting_error("", "synth", key, value, "expected a finite number (deg)")
        try:
            wheel = self.wheel
        except InputError as exc:
            raise InputError(
                f"synth wheel ({', '.join(f'{k} = {getattr(self, k)!r}' for k in WHEEL_FIELDS)}): "
                f"{exc}"
            ) from None
        if not isinstance(self.events, tuple) or not all(
            isinstance(e, EventSpec) for e in self.events
        ):
            raise setting_error("", "synth", "events", self.events, "expected a tuple of EventSpec")
        names = [e.name for e in self.events]
        if len(set(names)) != len(names):
            raise setting_error("", "synth", "events", names, "expected unique event names")
        if not self.slap_modes_hz or max(self.slap_modes_hz) >= self.fs_hz / 2:
            raise setting_error(
                "",
                "synth",
                "slap_modes_hz",
                self.slap_modes_hz,
                f"expected one or more frequencies 10 Hz – fs/2 ({self.fs_hz / 2:g} Hz)",
            )
        for key in ("pressure_fs_hz", "speed_fs_hz"):
            if getattr(self, key) > self.fs_hz:
                raise setting_error(
                    "",
                    "synth",
                    key,
                    getattr(self, key),
                    f"expected 100 Hz – fs_hz ({self.fs_hz:g} Hz)",
                )
        present = wheel.teeth_per_gap
        if self.weak_tooth is not None and not self.weak_tooth < present:
            raise setting_error(
                "",
                "synth",
                "weak_tooth",
                self.weak_tooth,
                f"expected a tooth index 0–{present - 1} (0 = first tooth after the gap) or None",
            )
        # the speed channel is an int16 at 0.125 rpm/LSB: keep the whole run inside it
        end_rpm = self.rpm + self.ramp_rpm_per_s * self.cycles * 120.0 / self.rpm
        if not 100 <= end_rpm <= 4000:
            raise setting_error(
                "",
                "synth",
                "ramp_rpm_per_s",
                self.ramp_rpm_per_s,
                f"expected a ramp that keeps the speed in 100–4000 rpm (ends near {end_rpm:.0f} rpm)",
            )

    @property
    def wheel(self) -> Wheel:
        """The crank wheel drawn, as the channel map's ``[crank]`` table gives it."""
        return Wheel(
            teeth=self.wheel_teeth,
            missing=self.wheel_missing,
            tdc_offset_deg=self.tdc_offset_deg,
            cam_angle_deg=self.cam_edge_deg,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (events as a list of tables).

        Returns
        -------
        dict
            Every field; events as a list of tables, the slap modes as a list.
        """
        out = asdict(self)
        out["events"] = [asdict(e) for e in self.events]
        out["slap_modes_hz"] = list(self.slap_modes_hz)
        return out
