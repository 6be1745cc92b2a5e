"""The scenario's ``faults:`` section: what goes wrong in the mine, as validated config.

Every fault is off by default; an empty (or absent) section changes nothing in a drive.
Groups and kinds (``<group>.<name>`` is the kind a dataset's meta.yaml records):

* ``map``: the world differs from the surveyed prior map (moved, removed, unmapped
  signs, swapped or duplicated texts);
* ``plates``: a plate is hard to read (mud, a hanging cable, knocked askew);
* ``camera``: blackout, glare, lens dirt, a dust zone;
* ``imu``: dropout, spikes, saturation, a stuck axis, a bias step;
* ``odometry``: a locked wheel, encoder dropout, a stuck reading, a tyre swap (radius
  scale), a steering offset step;
* ``time``: stamp jitter, duplicated and out-of-order messages, a gap of every stream.

Windows are ``{from_m, to_m}`` (route arc length of the vehicle) or ``{from_s, to_s}``
(drive time), exactly one pair; instants (``bias_step``, ``wheel_radius``,
``steering_offset``) are ``{at_m}`` or ``{at_s}``. Signs are named by ``sign:`` (the id the
world gives a sign, an int, or its text when that text is unique) or ``at_m:`` (the sign
nearest that arc length). Checks that need the built route (a sign that does not exist,
a window beyond the route's end, windows of one kind overlapping across units) run when
the layout is built: :mod:`minesim.faults.plan`. docs/simulator.md#faults has the lot.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)


# --------------------------------------------------------------------------- shapes

_MAX_S = 1.0e6  # any arc length / time beyond this is surely a typo


class Window(_Frozen):
    """``{from_m, to_m}`` or ``{from_s, to_s}``: exactly one pair, ``to`` after ``from``."""

    from_m: float | None = Field(None, ge=0.0, le=_MAX_S)
    to_m: float | None = Field(None, gt=0.0, le=_MAX_S)
    from_s: float | None = Field(None, ge=0.0, le=_MAX_S)
    to_s: float | None = Field(None, gt=0.0, le=_MAX_S)

    @model_validator(mode="after")
    def _one_pair(self) -> Window:
        by_m = (self.from_m is not None, self.to_m is not None)
        by_s = (self.from_s is not None, self.to_s is not None)
        if any(by_m) and any(by_s):
            raise ValueError("give either from_m/to_m (arc length) or from_s/to_s (time), not both")
        if not any(by_m) and not any(by_s):
            raise ValueError(
                "give a window: from_m and to_m (arc length) or from_s and to_s (time)"
            )
        if any(by_m) and not all(by_m):
            raise ValueError("from_m and to_m go together")
        if any(by_s) and not all(by_s):
            raise ValueError("from_s and to_s go together")
        lo, hi = self.bounds
        if hi <= lo:
            raise ValueError(f"the window must end after it starts (got {lo:g} to {hi:g})")
        return self

    @property
    def unit(self) -> Literal["m", "s"]:
        return "m" if self.from_m is not None else "s"

    @property
    def bounds(self) -> tuple[float, float]:
        if self.from_m is not None:
            return float(self.from_m), float(self.to_m)  # type: ignore[arg-type]
        return float(self.from_s), float(self.to_s)  # type: ignore[arg-type]


class Instant(_Frozen):
    """``{at_m}`` or ``{at_s}``: exactly one."""

    at_m: float | None = Field(None, ge=0.0, le=_MAX_S)
    at_s: float | None = Field(None, ge=0.0, le=_MAX_S)

    @model_validator(mode="after")
    def _one(self) -> Instant:
        if (self.at_m is None) == (self.at_s is None):
            raise ValueError("give exactly one of at_m (arc length) or at_s (time)")
        return self

    @property
    def unit(self) -> Literal["m", "s"]:
        return "m" if self.at_m is not None else "s"

    @property
    def value(self) -> float:
        return float(self.at_m if self.at_m is not None else self.at_s)  # type: ignore[arg-type]


SignId = int | str  # the world's id (1, 2, ...) or a unique sign text ("K0+350")


class SignRef(_Frozen):
    """``{sign: <id or text>}`` or ``{at_m: <arc length>}`` (the nearest sign)."""

    sign: SignId | None = None
    at_m: float | None = Field(None, ge=0.0, le=_MAX_S)

    @model_validator(mode="after")
    def _one(self) -> SignRef:
        if (self.sign is None) == (self.at_m is None):
            raise ValueError("give exactly one of sign (id or text) or at_m (the nearest sign)")
        return self


class _PlateFault(_Frozen):
    """A plate fault on one sign (``sign`` / ``at_m``) or at random (``rate``: each sign
    independently with this probability, from the faults' seeded stream)."""

    sign: SignId | None = None
    at_m: float | None = Field(None, ge=0.0, le=_MAX_S)
    rate: float | None = Field(None, ge=0.0, le=1.0)

    @model_validator(mode="after")
    def _one(self) -> _PlateFault:
        given = [n for n in ("sign", "at_m", "rate") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one of sign, at_m (a named sign) or rate (at random); got"
                f" {given or 'none'}"
            )
        return self


Stream = Literal["imu", "odometry", "camera"]
Sensor = Literal["gyro", "accel"]
Axis = Literal["x", "y", "z"]


# --------------------------------------------------------------------------- map


class MovedSign(SignRef):
    """The world's plate moved ``along_m`` along the wall (route direction) and
    ``across_m`` across it (up the wall); the map keeps the surveyed place."""

    along_m: float = Field(0.0, ge=-100.0, le=100.0)
    across_m: float = Field(0.0, ge=-2.0, le=2.0)

    @model_validator(mode="after")
    def _moves(self) -> MovedSign:
        if self.along_m == 0.0 and self.across_m == 0.0:
            raise ValueError("a moved sign needs along_m or across_m other than 0")
        return self


class UnmappedSign(_Frozen):
    """A plate in the world that the map lacks (a new sign the survey has not caught)."""

    at_m: float = Field(ge=0.0, le=_MAX_S)
    side: Literal["left", "right"] = "left"
    text: str = Field(
        min_length=1,
        max_length=16,
        pattern=r"^[A-Za-z0-9+\-/.#()]([A-Za-z0-9 +\-/.#()]*[A-Za-z0-9+\-/.#()])?$",
    )
    kind: Literal["mileage", "location", "equipment", "refuge", "escape", "junction"] = "location"


class SwappedTexts(_Frozen):
    """Plates ``a`` and ``b`` carry each other's text (and colours) in the world."""

    a: SignId
    b: SignId


class DuplicatedText(_Frozen):
    """The plate ``onto`` carries the text (and colours) of ``sign`` in the world."""

    sign: SignId
    onto: SignId


class MapFaults(_Frozen):
    moved_signs: list[MovedSign] = []
    removed_signs: list[SignRef] = []
    unmapped_signs: list[UnmappedSign] = []
    swapped_texts: list[SwappedTexts] = []
    duplicated_texts: list[DuplicatedText] = []


# --------------------------------------------------------------------------- plates


class MudFault(_PlateFault):
    """A dirt layer over ``cover_fraction`` of the plate face, from the bottom up."""

    cover_fraction: float = Field(ge=0.0, le=1.0)


class OcclusionFault(_PlateFault):
    """A dark hanging cable across the plate, ``cover_fraction`` of its face."""

    cover_fraction: float = Field(ge=0.0, le=1.0)


class TiltFault(_PlateFault):
    """The plate knocked askew: rotated ``tilt_deg`` about its normal (positive = counter-
    clockwise as read)."""

    tilt_deg: float = Field(ge=-90.0, le=90.0)


class PlateFaults(_Frozen):
    mud: list[MudFault] = []
    occlusion: list[OcclusionFault] = []
    tilt: list[TiltFault] = []


# --------------------------------------------------------------------------- camera


class GlareWindow(Window):
    """An oncoming lamp: a bright blob with bloom, ``intensity`` 1 = saturating core."""

    intensity: float = Field(1.0, gt=0.0, le=5.0)


class DustWindow(Window):
    """A dust-storm zone: extinction ``density`` [1/m] (transmission exp(-density * depth))."""

    density: float = Field(gt=0.0, le=2.0)
    rgb: tuple[float, float, float] = Field((0.42, 0.38, 0.32))


class LensDirt(_Frozen):
    """A fixed dirt pattern on the lens: ``coverage`` of the image, blended at ``opacity``,
    from ``from_s`` (drive time) or ``from_m`` (arc length) on; from the start by default."""

    coverage: float = Field(gt=0.0, le=1.0)
    opacity: float = Field(gt=0.0, le=1.0)
    from_s: float | None = Field(None, ge=0.0, le=_MAX_S)
    from_m: float | None = Field(None, ge=0.0, le=_MAX_S)

    @model_validator(mode="after")
    def _at_most_one(self) -> LensDirt:
        if self.from_s is not None and self.from_m is not None:
            raise ValueError("give at most one of from_s or from_m")
        return self

    @property
    def start(self) -> Instant:
        if self.from_m is not None:
            return Instant(at_m=self.from_m)
        return Instant(at_s=self.from_s or 0.0)


class CameraFaults(_Frozen):
    blackout: list[Window] = []
    glare: list[GlareWindow] = []
    lens_dirt: LensDirt | None = None
    dust: list[DustWindow] = []


# --------------------------------------------------------------------------- imu


class ImuSpikes(_Frozen):
    """Isolated samples with ``±gyro_rad_s`` added on one gyro axis and ``±accel_m_s2`` on
    one accelerometer axis (axes and signs drawn), at ``rate_hz`` on average."""

    rate_hz: float = Field(gt=0.0, le=100.0)
    gyro_rad_s: float = Field(0.0, ge=0.0, le=100.0)
    accel_m_s2: float = Field(0.0, ge=0.0, le=1000.0)

    @model_validator(mode="after")
    def _some(self) -> ImuSpikes:
        if self.gyro_rad_s == 0.0 and self.accel_m_s2 == 0.0:
            raise ValueError("spikes need gyro_rad_s or accel_m_s2 above 0")
        return self


class ImuSaturation(_Frozen):
    """Readings clipped to ±``gyro_rad_s`` / ±``accel_m_s2`` (None: that sensor unclipped)."""

    gyro_rad_s: float | None = Field(None, gt=0.0, le=100.0)
    accel_m_s2: float | None = Field(None, gt=0.0, le=1000.0)

    @model_validator(mode="after")
    def _some(self) -> ImuSaturation:
        if self.gyro_rad_s is None and self.accel_m_s2 is None:
            raise ValueError("saturation needs gyro_rad_s or accel_m_s2")
        return self


class StuckAxis(Window):
    """One axis repeats its last value before the window, inside the window."""

    sensor: Sensor
    axis: Axis


class BiasStep(Instant):
    """``step`` (rad/s or m/s^2) added to one axis from the instant on."""

    sensor: Sensor
    axis: Axis
    step: float = Field(ge=-100.0, le=100.0)


class ImuFaults(_Frozen):
    dropout: list[Window] = []
    spikes: ImuSpikes | None = None
    saturation: ImuSaturation | None = None
    stuck_axis: list[StuckAxis] = []
    bias_step: list[BiasStep] = []


# --------------------------------------------------------------------------- odometry


class WheelRadius(Instant):
    """Tyre swap: the wheel speed scaled by ``scale`` from the instant on."""

    scale: float = Field(gt=0.5, lt=2.0)


class SteeringOffset(Instant):
    """``offset_deg`` added to the reported steering from the instant on."""

    offset_deg: float = Field(ge=-20.0, le=20.0)


class OdometryFaults(_Frozen):
    locked_wheel: list[Window] = []
    encoder_dropout: list[Window] = []
    stuck: list[Window] = []
    wheel_radius: list[WheelRadius] = []
    steering_offset: list[SteeringOffset] = []


# --------------------------------------------------------------------------- time


class Jitter(_Frozen):
    """Stamps perturbed by N(0, sigma_ms^2) (rows stay in the order written)."""

    sigma_ms: float = Field(gt=0.0, le=1000.0)
    streams: list[Stream] = Field(["imu", "odometry"], min_length=1)


class RateStreams(_Frozen):
    """Each message of ``streams`` affected with probability ``rate``."""

    rate: float = Field(ge=0.0, le=1.0)
    streams: list[Stream] = Field(["imu", "odometry"], min_length=1)


class TimeFaults(_Frozen):
    jitter: Jitter | None = None
    duplicates: RateStreams | None = None
    out_of_order: RateStreams | None = None
    gap: list[Window] = []


# --------------------------------------------------------------------------- all


class FaultsConfig(_Frozen):
    """The ``faults:`` section of a scenario (every group optional, all off by default)."""

    map: MapFaults = MapFaults()
    plates: PlateFaults = PlateFaults()
    camera: CameraFaults = CameraFaults()
    imu: ImuFaults = ImuFaults()
    odometry: OdometryFaults = OdometryFaults()
    time: TimeFaults = TimeFaults()

    @property
    def enabled(self) -> bool:
        """Whether any fault is configured (an empty section is the same as none)."""
        return self != FaultsConfig()
