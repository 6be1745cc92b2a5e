"""Faults resolved on the built route: which signs, which windows, checked before any
file is written.

:func:`plan_faults` takes the validated ``faults:`` section, the route and the world's
signs (as :func:`minesim.signs.layout.place_signs` placed them: the survey) and returns a
:class:`FaultPlan`: the signs of the world (moved, removed, added, repainted), the signs
of the prior map (the survey: unchanged), each faulty plate's effect, and every timed
fault as a window in arc length or time. A reference that does not resolve raises
:class:`~minesim.errors.ScenarioError` naming ``faults.<group>.<name>[i].<field>``.

Every random draw comes from the faults' own seeded stream (``minesim.build``'s stage
stream 2), split once more per group, so faults never change any other stream and one
group's settings never change another group's draws.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from minesim.errors import ScenarioError
from minesim.faults.config import FaultsConfig, Instant, SignRef, Window
from minesim.roadway.centerline import Route
from minesim.roadway.cross_section import CrossSection
from minesim.scenario import Scenario
from minesim.signs.model import Sign

# The stretch of road where a sign can be read: from this far before it to this far after
# (the contract's t_start/t_end of map and plate faults).
READ_BEFORE_M = 25.0
READ_AFTER_M = 5.0

# Sub-streams of the faults stream (SeedSequence children), one per consumer.
_SUB_PLATES, _SUB_CAMERA, _SUB_IMU, _SUB_ODOMETRY, _SUB_TIME = range(5)
_N_SUB = 5


@dataclass(frozen=True, slots=True)
class PlateEffect:
    """What a plate fault does to one plate (the map is unchanged)."""

    mud_fraction: float = 0.0
    occlusion_fraction: float = 0.0
    tilt_deg: float = 0.0
    seed: int = 0  # pattern of the mud edge and the cable's sag


@dataclass(frozen=True, slots=True)
class SignFault:
    """A map or plate fault on one sign (exists all drive long; read near ``s_m``)."""

    kind: str  # "map.moved_sign", "plates.mud", ...
    sign_id: int
    s_m: float  # the sign's arc length (where the world's plate is; removed: the map's)
    detail: Mapping[str, Any]


@dataclass(frozen=True, slots=True)
class TimedFault:
    """A window (``lo < hi``) or an instant (``lo == hi``, active from then on) in arc
    length (``unit == "m"``) or drive time (``"s"``); ``hi`` is ``inf`` for whole-drive
    faults."""

    kind: str
    unit: Literal["m", "s"]
    lo: float
    hi: float
    params: Mapping[str, Any]
    index: int = 0  # position in its list in the scenario

    @property
    def instant(self) -> bool:
        return self.lo == self.hi


@dataclass(frozen=True, slots=True, eq=False)
class FaultPlan:
    config: FaultsConfig
    world_signs: tuple[Sign, ...]
    map_signs: tuple[Sign, ...]
    plate_effects: Mapping[int, PlateEffect]
    sign_faults: tuple[SignFault, ...]
    timed: tuple[TimedFault, ...]
    seeds: tuple[np.random.SeedSequence, ...] = field(default=())

    def rng(self, sub: int) -> np.random.Generator:
        """A fresh generator of one sub-stream (the same draws on every call)."""
        return np.random.default_rng(self.seeds[sub])

    def timed_of(self, kind: str) -> tuple[TimedFault, ...]:
        return tuple(f for f in self.timed if f.kind == kind)


def faults_seed(scenario: Scenario) -> np.random.SeedSequence:
    """The faults' stream: child 2 of the scenario seed's SeedSequence (layout is 0,
    survey 1; spawning a child by index never changes the others)."""
    return np.random.SeedSequence(scenario.seed).spawn(3)[2]


def nominal_schedule(route: Route) -> tuple[np.ndarray, np.ndarray]:
    """(s_m, t_s): when the scripted driver's speed profile reaches each centerline sample
    (standing ``start_delay_s`` first). Used to check time windows against the drive's
    length and to compare windows given in different units."""
    from minesim.driver import DriverParams, speed_profile

    params = DriverParams()
    cl = route.centerline
    v = np.maximum(speed_profile(cl, params), 0.5)
    ds = np.diff(cl.s_m)
    t = params.start_delay_s + np.concatenate([[0.0], np.cumsum(ds / (0.5 * (v[:-1] + v[1:])))])
    return cl.s_m, t


class _Ctx:
    def __init__(self, scenario: Scenario, route: Route, signs: Sequence[Sign]) -> None:
        self.source = scenario.source_path or f"<scenario {scenario.name}>"
        self.length = route.centerline.length_m
        self.signs = {s.id: s for s in signs}
        self.s_sched, self.t_sched = nominal_schedule(route)
        self.t_end = float(self.t_sched[-1])

    def error(self, path: str, problem: str) -> ScenarioError:
        return ScenarioError(self.source, f"faults.{path}", problem)

    def sign(self, ref: int | str, path: str) -> Sign:
        if isinstance(ref, int):
            if ref in self.signs:
                return self.signs[ref]
            ids = sorted(self.signs)
            raise self.error(
                path,
                f"no sign with id {ref}; allowed: the world's sign ids"
                f" {ids[0] if ids else '-'} to {ids[-1] if ids else '-'} or a sign's text",
            )
        hits = [s for s in self.signs.values() if s.text == ref]
        if len(hits) == 1:
            return hits[0]
        if not hits:
            some = ", ".join(s.text for s in list(self.signs.values())[:4])
            raise self.error(
                path,
                f"no sign with text {ref!r}; allowed: a sign id or a sign's text ({some}, ...)",
            )
        raise self.error(
            path,
            f"text {ref!r} is on {len(hits)} signs (ids {[s.id for s in hits]}); name it by id",
        )

    def sign_ref(self, ref: SignRef, path: str) -> Sign:
        if ref.sign is not None:
            return self.sign(ref.sign, f"{path}.sign")
        assert ref.at_m is not None
        if ref.at_m > self.length:
            raise self.error(
                f"{path}.at_m",
                f"{ref.at_m:g} m is beyond the route's end; allowed: 0 to {self.length:.1f} m",
            )
        return min(self.signs.values(), key=lambda s: (abs(s.s_m - ref.at_m), s.id))

    def nominal_t(self, s_m: float) -> float:
        return float(np.interp(s_m, self.s_sched, self.t_sched))

    def window(self, w: Window, path: str) -> tuple[float, float]:
        lo, hi = w.bounds
        if w.unit == "m":
            if lo >= self.length:
                raise self.error(
                    f"{path}.from_m",
                    f"{lo:g} m is beyond the route's end; allowed: below {self.length:.1f} m",
                )
            if hi > self.length:
                raise self.error(
                    f"{path}.to_m",
                    f"{hi:g} m is beyond the route's end; allowed: up to {self.length:.1f} m",
                )
        else:
            if lo >= self.t_end:
                raise self.error(
                    f"{path}.from_s",
                    f"{lo:g} s is after the drive's end; allowed: below {self.t_end:.1f} s"
                    " (the scripted driver's nominal time to the route's end)",
                )
            if hi > self.t_end:
                raise self.error(
                    f"{path}.to_s",
                    f"{hi:g} s is after the drive's end; allowed: up to {self.t_end:.1f} s"
                    " (the scripted driver's nominal time to the route's end)",
                )
        return lo, hi

    def instant(self, at: Instant, path: str) -> float:
        if at.unit == "m" and at.value >= self.length:
            raise self.error(
                f"{path}.at_m",
                f"{at.value:g} m is beyond the route's end; allowed: below {self.length:.1f} m",
            )
        if at.unit == "s" and at.value >= self.t_end:
            raise self.error(
                f"{path}.at_s",
                f"{at.value:g} s is after the drive's end; allowed: below {self.t_end:.1f} s",
            )
        return at.value

    def nominal_span(self, f: TimedFault) -> tuple[float, float]:
        if f.unit == "s":
            return f.lo, f.hi
        return self.nominal_t(f.lo), self.nominal_t(f.hi)


def plan_faults(
    scenario: Scenario, route: Route, cross_section: CrossSection, signs: Sequence[Sign]
) -> FaultPlan:
    """Resolve ``scenario.faults`` on the route and its surveyed signs (ScenarioError on
    any reference that does not resolve)."""
    cfg = scenario.faults
    ctx = _Ctx(scenario, route, signs)
    seeds = tuple(faults_seed(scenario).spawn(_N_SUB))
    world, sign_faults = _map_faults(scenario, route, cross_section, ctx)
    effects, plate_faults = _plate_faults(
        cfg, world, ctx, np.random.default_rng(seeds[_SUB_PLATES])
    )
    timed = _timed_faults(cfg, ctx)
    return FaultPlan(
        config=cfg,
        world_signs=tuple(sorted(world.values(), key=lambda s: s.id)),
        map_signs=tuple(signs),
        plate_effects=effects,
        sign_faults=tuple(sign_faults + plate_faults),
        timed=timed,
        seeds=seeds,
    )


# --------------------------------------------------------------------------- map


def _map_faults(
    scenario: Scenario, route: Route, cross: CrossSection, ctx: _Ctx
) -> tuple[dict[int, Sign], list[SignFault]]:
    from minesim.signs.layout import END_MARGIN_M, MIN_CLEARANCE_M, _mount_plate
    from minesim.signs.texture import plate_width_for_text

    m = scenario.faults.map
    sc = scenario.signs
    world = dict(ctx.signs)
    out: list[SignFault] = []
    touched: dict[int, str] = {}

    def claim(sign: Sign, path: str) -> None:
        if sign.id in touched:
            raise ctx.error(
                path,
                f"sign {sign.id} ({sign.text}) already has a map fault ({touched[sign.id]});"
                " allowed: one map fault per sign",
            )
        touched[sign.id] = path

    def mount(s_m: float, side: str, width: float, height: float, mh: float):
        return _mount_plate(
            route.centerline,
            cross,
            s_m,
            side,
            width,
            height,
            sc.plate_thickness_m,
            mh,
            sc.wall_gap_m,
            math.radians(sc.facing_angle_deg),
        )

    def fits(s_m: float, width: float) -> bool:
        return END_MARGIN_M + width / 2 <= s_m <= ctx.length - END_MARGIN_M - width / 2

    for i, mv in enumerate(m.moved_signs):
        path = f"map.moved_signs[{i}]"
        sign = ctx.sign_ref(mv, path)
        claim(sign, path)
        s_new = sign.s_m + mv.along_m
        if not fits(s_new, sign.width_m):
            raise ctx.error(
                f"{path}.along_m",
                f"moves sign {sign.id} to s = {s_new:.1f} m, off the route; allowed: the plate"
                f" stays within {END_MARGIN_M:g} m of both ends (0 to {ctx.length:.1f} m)",
            )
        mh = sign.mounting_height_m + mv.across_m
        top, bottom = mh + sign.height_m / 2, mh - sign.height_m / 2
        if (
            bottom <= 0.0
            or top >= cross.height_m
            or cross.half_width_at(top) < 0.75 * cross.width_m / 2
        ):
            raise ctx.error(
                f"{path}.across_m",
                f"puts the plate at {mh:.2f} m above the floor, off the wall; allowed: plate"
                " bottom above the floor and top below the arch",
            )
        center, normal, _ = mount(s_new, sign.side, sign.width_m, sign.height_m, mh)
        world[sign.id] = dataclasses.replace(
            sign,
            s_m=float(s_new),
            mounting_height_m=float(mh),
            center_m=tuple(float(v) for v in center),
            normal=tuple(float(v) for v in normal),
        )
        out.append(
            SignFault(
                "map.moved_sign",
                sign.id,
                float(s_new),
                {
                    "along_m": mv.along_m,
                    "across_m": mv.across_m,
                    "text": sign.text,
                    "map_s_m": sign.s_m,
                    "map_position_m": list(sign.center_m),
                    "world_position_m": [float(v) for v in center],
                },
            )
        )

    for i, ref in enumerate(m.removed_signs):
        path = f"map.removed_signs[{i}]"
        sign = ctx.sign_ref(ref, path)
        claim(sign, path)
        del world[sign.id]
        out.append(SignFault("map.removed_sign", sign.id, sign.s_m, {"text": sign.text}))

    def repaint(target: Sign, source: Sign) -> Sign:
        return dataclasses.replace(world[target.id], text=source.text, kind=source.kind)

    for i, sw in enumerate(m.swapped_texts):
        path = f"map.swapped_texts[{i}]"
        a, b = ctx.sign(sw.a, f"{path}.a"), ctx.sign(sw.b, f"{path}.b")
        if a.id == b.id:
            raise ctx.error(f"{path}.b", "a sign cannot swap texts with itself")
        claim(a, f"{path}.a")
        claim(b, f"{path}.b")
        world[a.id], world[b.id] = repaint(a, b), repaint(b, a)
        for x, y in ((a, b), (b, a)):
            out.append(
                SignFault(
                    "map.swapped_texts",
                    x.id,
                    world[x.id].s_m,
                    {
                        "map_text": x.text,
                        "world_text": y.text,
                        "pair": [a.id, b.id],
                    },
                )
            )

    for i, dup in enumerate(m.duplicated_texts):
        path = f"map.duplicated_texts[{i}]"
        src, onto = ctx.sign(dup.sign, f"{path}.sign"), ctx.sign(dup.onto, f"{path}.onto")
        if src.id == onto.id:
            raise ctx.error(f"{path}.onto", "onto must be another sign than sign")
        claim(onto, f"{path}.onto")
        world[onto.id] = repaint(onto, src)
        out.append(
            SignFault(
                "map.duplicated_text",
                onto.id,
                world[onto.id].s_m,
                {
                    "map_text": onto.text,
                    "world_text": src.text,
                    "text_of": src.id,
                },
            )
        )

    next_id = max(ctx.signs, default=0) + 1
    for i, un in enumerate(m.unmapped_signs):
        path = f"map.unmapped_signs[{i}]"
        width = plate_width_for_text(un.text, sc.plate_height_m, sc.plate_width_m)
        if not fits(un.at_m, width):
            raise ctx.error(
                f"{path}.at_m",
                f"a {width:.2f} m plate at {un.at_m:g} m does not fit on the route; allowed:"
                f" {END_MARGIN_M + width / 2:.2f} to {ctx.length - END_MARGIN_M - width / 2:.2f} m",
            )
        for other in world.values():
            if (
                other.side == un.side
                and abs(other.s_m - un.at_m) < (other.width_m + width) / 2 + MIN_CLEARANCE_M
            ):
                raise ctx.error(
                    f"{path}.at_m",
                    f"the plate at {un.at_m:g} m ({un.side}) overlaps sign {other.id}"
                    f" ({other.text}) at {other.s_m:.1f} m; allowed: free wall",
                )
        center, normal, _ = mount(un.at_m, un.side, width, sc.plate_height_m, sc.mounting_height_m)
        sign = Sign(
            id=next_id,
            kind=un.kind,
            text=un.text,
            s_m=float(un.at_m),
            side=un.side,
            center_m=tuple(float(v) for v in center),
            normal=tuple(float(v) for v in normal),
            width_m=float(width),
            height_m=float(sc.plate_height_m),
            mounting_height_m=float(sc.mounting_height_m),
            thickness_m=float(sc.plate_thickness_m),
        )
        world[next_id] = sign
        out.append(
            SignFault(
                "map.unmapped_sign",
                next_id,
                sign.s_m,
                {
                    "text": un.text,
                    "side": un.side,
                    "kind": un.kind,
                    "position_m": list(sign.center_m),
                },
            )
        )
        next_id += 1
    return world, out


# --------------------------------------------------------------------------- plates


def _plate_faults(
    cfg: FaultsConfig, world: dict[int, Sign], ctx: _Ctx, rng: np.random.Generator
) -> tuple[dict[int, PlateEffect], list[SignFault]]:
    effects: dict[int, dict[str, float]] = {}
    out: list[SignFault] = []
    ordered = sorted(world.values(), key=lambda s: s.id)
    kinds = (
        ("mud", "mud_fraction", "cover_fraction"),
        ("occlusion", "occlusion_fraction", "cover_fraction"),
        ("tilt", "tilt_deg", "tilt_deg"),
    )
    for name, attr, param in kinds:
        for i, fault in enumerate(getattr(cfg.plates, name)):
            path = f"plates.{name}[{i}]"
            value = float(getattr(fault, param))
            if fault.rate is not None:
                draws = rng.random(len(ordered))  # one draw per sign, always
                hit = [s for s, u in zip(ordered, draws, strict=True) if u < fault.rate]
            else:
                ref = SignRef(sign=fault.sign, at_m=fault.at_m)
                sign = ctx.sign_ref(ref, path)
                if sign.id not in world:
                    raise ctx.error(
                        f"{path}.sign",
                        f"sign {sign.id} is removed by a map fault; no plate to soil",
                    )
                hit = [world[sign.id]]
            for sign in hit:
                effects.setdefault(sign.id, {})[attr] = value
                detail = {param: value, "text": sign.text}
                if fault.rate is not None:
                    detail["rate"] = fault.rate
                out.append(SignFault(f"plates.{name}", sign.id, sign.s_m, detail))
    resolved = {
        sid: PlateEffect(**vals, seed=int(rng.integers(0, 2**31 - 1)))
        for sid, vals in sorted(effects.items())
    }
    return resolved, out


# --------------------------------------------------------------------------- timed


def _timed_faults(cfg: FaultsConfig, ctx: _Ctx) -> tuple[TimedFault, ...]:
    out: list[TimedFault] = []
    inf = math.inf

    def windows(group: str, name: str, items: Sequence[Window], params: Any) -> None:
        made: list[TimedFault] = []
        for i, w in enumerate(items):
            path = f"{group}.{name}[{i}]"
            lo, hi = ctx.window(w, path)
            made.append(TimedFault(f"{group}.{name}", w.unit, lo, hi, params(w), i))
        # Windows of one kind must not overlap (across units: on the nominal schedule).
        spans = sorted(((ctx.nominal_span(f), f) for f in made), key=lambda p: p[0])
        for (a, fa), (b, fb) in itertools.pairwise(spans):
            same = fa.unit == fb.unit
            if (fb.lo < fa.hi) if same else (b[0] < a[1]):
                later = fb
                raise ctx.error(
                    f"{group}.{name}[{later.index}].from_{later.unit}",
                    f"overlaps {group}.{name}[{fa.index}] ({fa.lo:g} to {fa.hi:g} {fa.unit})"
                    + ("" if same else ", compared on the scripted driver's nominal schedule")
                    + "; allowed: windows of one kind that do not overlap",
                )
        out.extend(made)

    def instants(group: str, name: str, items: Sequence[Instant], params: Any) -> None:
        for i, at in enumerate(items):
            v = ctx.instant(at, f"{group}.{name}[{i}]")
            out.append(TimedFault(f"{group}.{name}", at.unit, v, v, params(at), i))

    def whole(kind: str, params: Mapping[str, Any], start: Instant | None = None) -> None:
        if start is None:
            out.append(TimedFault(kind, "s", 0.0, inf, params))
        else:
            v = ctx.instant(start, kind.replace(".", "."))
            out.append(TimedFault(kind, start.unit, v, inf, params))

    cam, imu, odo, tm = cfg.camera, cfg.imu, cfg.odometry, cfg.time
    windows("camera", "blackout", cam.blackout, lambda w: {})
    windows("camera", "glare", cam.glare, lambda w: {"intensity": w.intensity})
    windows("camera", "dust", cam.dust, lambda w: {"density": w.density, "rgb": list(w.rgb)})
    if cam.lens_dirt is not None:
        d = cam.lens_dirt
        whole("camera.lens_dirt", {"coverage": d.coverage, "opacity": d.opacity}, d.start)
    windows("imu", "dropout", imu.dropout, lambda w: {})
    if imu.spikes is not None:
        whole("imu.spikes", imu.spikes.model_dump())
    if imu.saturation is not None:
        whole("imu.saturation", imu.saturation.model_dump())
    windows("imu", "stuck_axis", imu.stuck_axis, lambda w: {"sensor": w.sensor, "axis": w.axis})
    instants(
        "imu",
        "bias_step",
        imu.bias_step,
        lambda a: {"sensor": a.sensor, "axis": a.axis, "step": a.step},
    )
    windows("odometry", "locked_wheel", odo.locked_wheel, lambda w: {})
    windows("odometry", "encoder_dropout", odo.encoder_dropout, lambda w: {})
    windows("odometry", "stuck", odo.stuck, lambda w: {})
    instants("odometry", "wheel_radius", odo.wheel_radius, lambda a: {"scale": a.scale})
    instants(
        "odometry", "steering_offset", odo.steering_offset, lambda a: {"offset_deg": a.offset_deg}
    )
    if tm.jitter is not None:
        whole("time.jitter", tm.jitter.model_dump())
    if tm.duplicates is not None:
        whole("time.duplicates", tm.duplicates.model_dump())
    if tm.out_of_order is not None:
        whole("time.out_of_order", tm.out_of_order.model_dump())
    windows("time", "gap", tm.gap, lambda w: {})
    return tuple(out)
