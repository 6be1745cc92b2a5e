"""The methods compared on identical inputs: the paper's, its ablations and the baselines.

Each method is built from the prior map by a factory and follows
``localizer.protocol.Localizer``. ``uses_fixes`` says whether it is handed the sign fixes
(every such method gets fixes from the same sign observations, associated with its own
prior pose); ``ablation`` marks the variants of the paper's method run with ``--ablations``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from localizer.baselines.ekf import OdometryEkf
from localizer.baselines.particle_filter import MapParticleFilter
from localizer.core.can_localizer import CanLocalizer
from localizer.core.params import CanLocalizerParams, PoseCellParams
from localizer.map import PriorMap
from localizer.protocol import Localizer


@dataclass(frozen=True, slots=True)
class MethodSpec:
    name: str  # short id: file names, metrics keys
    label: str  # row name in the report
    uses_fixes: bool
    build: Callable[[PriorMap], Localizer]
    ablation: bool = False


def _can(
    boundary: bool, roadway: bool, k_h: float | None = None
) -> Callable[[PriorMap], Localizer]:
    def build(prior: PriorMap) -> Localizer:
        params = CanLocalizerParams()
        if k_h is not None:
            params = dataclasses.replace(
                params, pose_cells=dataclasses.replace(PoseCellParams(), k_h=k_h)
            )
        return CanLocalizer(
            params,
            boundary=prior.boundary if boundary else None,
            roadway=prior.roadway if roadway else None,
        )

    return build


METHODS: tuple[MethodSpec, ...] = (
    MethodSpec("ours", "Ours: HD cells + CAN + boundary + sign fixes", True, _can(True, True)),
    MethodSpec(
        "dead_reckoning", "IMU + wheel odometer integration (EKF)", False, lambda m: OdometryEkf()
    ),
    MethodSpec("plain_can", "Plain CAN, no constraints (RatSLAM-style)", False, _can(False, False)),
    MethodSpec(
        "ekf_fixes", "EKF + the same sign fixes", True, lambda m: OdometryEkf(use_fixes=True)
    ),
    MethodSpec(
        "particle_filter",
        "Particle filter + boundary + sign fixes",
        True,
        lambda m: MapParticleFilter(boundary=m.boundary),
    ),
)

ABLATIONS: tuple[MethodSpec, ...] = (
    MethodSpec("ours_no_boundary", "Ours without the boundary", True, _can(False, True), True),
    MethodSpec("ours_no_fixes", "Ours without sign fixes", False, _can(True, True), True),
    MethodSpec(
        "ours_no_hd",
        "Ours without the HD model (k_h = 0, no roadway heading)",
        True,
        _can(True, False, k_h=0.0),
        True,
    ),
    # Without signs: which constraint carries the CAN, the boundary or the HD model?
    MethodSpec(
        "ours_no_fixes_no_boundary",
        "Ours without sign fixes and without the boundary",
        False,
        _can(False, True),
        True,
    ),
    MethodSpec(
        "ours_no_fixes_no_hd",
        "Ours without sign fixes and without the HD model (k_h = 0, no roadway heading)",
        False,
        _can(True, False, k_h=0.0),
        True,
    ),
)


def select_methods(
    names: list[str] | None = None, *, ablations: bool = False
) -> tuple[MethodSpec, ...]:
    """The default five (plus the ablations), or the named ones in the order given."""
    everything = {m.name: m for m in (*METHODS, *ABLATIONS)}
    if names is None:
        return METHODS + (ABLATIONS if ablations else ())
    unknown = [n for n in names if n not in everything]
    if unknown:
        raise ValueError(f"unknown methods {unknown}; known: {sorted(everything)}")
    return tuple(everything[n] for n in names)
