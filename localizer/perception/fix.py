"""Sign observation → matched landmark → PnP → absolute pose fix (seed 2.3.3, Appendix B).

The glue between the reader (:mod:`localizer.perception.types`), joint likelihood
matching (:mod:`localizer.perception.matching`) and plate PnP
(:mod:`localizer.perception.pnp`), with the gates that only make sense over the whole
chain: the fix may not jump too far from the prior it corrects (a wrong sign that got
through matching moves the pose by the distance between two look-alike signs), and two
plates of one frame may not claim the same landmark (then at least one is wrong, and it
is not known which). Every rejection says where in the chain it happened and why.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace

from localizer.map import PriorMap
from localizer.perception.matching import LandmarkMatcher, MatchingParams, MatchResult, PlanarPose
from localizer.perception.pnp import PnPParams, PnPResult, solve_plate_pnp
from localizer.perception.types import FrameReading, SignObservation
from localizer.types import CameraInfo, PoseFix, wrap_angle


@dataclass(frozen=True, slots=True)
class FixGateParams:
    """Gates of the whole chain. "here": the paper is silent on them."""

    # [m] largest distance between the fix and the prior position. Matching already bounds
    # the observed-vs-mapped plate disagreement (≈ 2 m at its default min_score); this
    # catches what slips past it; here
    max_jump_m: float = 4.0
    max_heading_jump_rad: float = math.radians(10.0)  # [rad] likewise for the heading; here

    def __post_init__(self) -> None:
        for name in ("max_jump_m", "max_heading_jump_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"FixGateParams.{name} = {value!r}: must be finite and > 0")


@dataclass(frozen=True, slots=True, eq=False)
class FixOutcome:
    """What became of one observation: a fix, or the stage and reason it was rejected.

    ``reason`` is "" for a fix, else "read:<why>" (the reader's
    :attr:`~localizer.perception.types.SignObservation.rejection` of a read it accepted:
    "shape", "rough"), "match:<why>" (see
    :class:`~localizer.perception.matching.MatchResult`), "pnp:<why>" (see
    :class:`~localizer.perception.pnp.PnPResult`), "jump" (fix too far from the prior) or
    "duplicate_landmark" (another plate of the frame matched the same landmark).
    """

    observation: SignObservation
    fix: PoseFix | None
    reason: str
    match: MatchResult | None = None
    pnp: PnPResult | None = None

    @property
    def landmark_id(self) -> int | None:
        return None if self.match is None else self.match.landmark_id


class SignFixer:
    """Turns sign observations into pose fixes against one prior map and camera."""

    def __init__(
        self,
        prior_map: PriorMap,
        camera: CameraInfo,
        matching: MatchingParams | None = None,
        pnp: PnPParams | None = None,
        gates: FixGateParams | None = None,
    ) -> None:
        self.prior_map = prior_map
        self.camera = camera
        self.matcher = LandmarkMatcher(prior_map, camera, matching or MatchingParams())
        self.pnp_params = pnp or PnPParams()
        self.gates = gates or FixGateParams()

    def fix(self, observation: SignObservation, prior: PlanarPose,
            t_s: float | None = None) -> FixOutcome:
        """Match one observation and solve its pose; ``t_s`` defaults to the observation's."""
        if observation.text and observation.rejection and not observation.truncated:
            # read and in the dictionary, but the reader said why its corners cannot be
            # trusted (a quad of another shape than the mapped plate's, rough corners)
            reason = observation.rejection.split()[0].rstrip(":")
            return FixOutcome(observation, None, f"read:{reason}")
        match = self.matcher.match(observation, prior)
        if match.landmark_id is None:
            return FixOutcome(observation, None, f"match:{match.reason}", match)
        landmark = self.prior_map.landmark(match.landmark_id)
        time_s = observation.t_s if t_s is None else t_s
        params = self.pnp_params
        if math.isfinite(observation.corner_sigma_px):  # the detector knows its corners best
            params = replace(params, corner_sigma_px=observation.corner_sigma_px)
        result = solve_plate_pnp(
            observation.corners_px, landmark, self.camera, prior, params, time_s
        )
        if result.fix is None:
            return FixOutcome(observation, None, f"pnp:{result.reason}", match, result)
        fix = result.fix
        jump = math.hypot(fix.x_m - prior.x_m, fix.y_m - prior.y_m)
        turn = abs(wrap_angle(fix.theta_rad - prior.theta_rad))
        if jump > self.gates.max_jump_m or turn > self.gates.max_heading_jump_rad:
            return FixOutcome(observation, None, "jump", match, result)
        return FixOutcome(observation, fix, "", match, result)

    def fix_frame(self, reading: FrameReading, prior: PlanarPose) -> tuple[FixOutcome, ...]:
        """Every observation of one frame; plates claiming one landmark are all rejected."""
        t_s = None if math.isnan(reading.t_s) else reading.t_s
        outcomes = [self.fix(obs, prior, t_s) for obs in reading.observations]
        claims = Counter(o.landmark_id for o in outcomes if o.landmark_id is not None)
        return tuple(
            FixOutcome(o.observation, None, "duplicate_landmark", o.match, o.pnp)
            if o.landmark_id is not None and claims[o.landmark_id] > 1
            else o
            for o in outcomes
        )
