"""Plate PnP (seed Appendix B.2): exactness, covariance honesty, IPPE ambiguity, gates.

Synthetic scenes with the vehicle camera of :mod:`localizer.testing.scenes` (640x480,
fovy 45°, 4.05 m ahead of the rear axle, 2.0 m up, pitched 3° down). Corners are exact
projections, plus seeded Gaussian noise where stated.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy import stats

from localizer.errors import InputError
from localizer.map import Landmark
from localizer.perception.matching import PlanarPose, camera_pose_in_map
from localizer.perception.pnp import (
    PnPParams,
    T_world_plate,
    plate_object_points,
    solve_plate_pnp,
)
from localizer.testing.scenes import T_BODY_CAM, VEHICLE_CAMERA, K, in_image, project
from localizer.types import CameraInfo

CAMERA = VEHICLE_CAMERA
EXACT_MAP = PnPParams(landmark_position_sigma_m=0.0, landmark_normal_sigma_rad=0.0)
NO_INFO_GATE = dict(max_position_sigma_m=100.0, max_heading_sigma_rad=1.0)


def roadway_view(
    rng: np.random.Generator, range_lo: float, range_hi: float, width_m: float = 1.14
) -> tuple[PlanarPose, Landmark, np.ndarray]:
    """A wall plate in a straight 5.2 m roadway along +x, seen by a vehicle driving it."""
    while True:
        body = PlanarPose(rng.uniform(-1.0, 1.0) + 500.0, rng.uniform(-1.0, 1.0) - 300.0,
                          rng.normal(0.0, math.radians(5.0)))
        side = rng.choice([-1.0, 1.0])
        cam = camera_pose_in_map(body, CAMERA)[:3, 3]
        distance = rng.uniform(range_lo, range_hi)
        lateral = abs(side * 2.6 - (cam[1] + 300.0))
        if distance <= lateral + 0.2:
            continue
        centre = [cam[0] + math.sqrt(distance**2 - lateral**2), side * 2.6 - 300.0,
                  rng.uniform(1.7, 1.9)]
        plate = Landmark(1, "K0+050", centre, [0.0, -side, 0.0], centre[2], width_m, 0.3)
        uv = project(plate, body)
        if in_image(uv):
            return body, plate, uv


def any_view(
    rng: np.random.Generator, range_lo: float, range_hi: float
) -> tuple[PlanarPose, Landmark, np.ndarray]:
    """Any heading, plate at any bearing in view, seen up to 75° off its normal."""
    while True:
        body = PlanarPose(rng.uniform(-800, 800), rng.uniform(-800, 800), rng.uniform(-3, 3))
        cam = camera_pose_in_map(body, CAMERA)[:3, 3]
        look = body.theta_rad + rng.uniform(-0.5, 0.5)
        distance = rng.uniform(range_lo, range_hi)
        centre = [cam[0] + distance * math.cos(look), cam[1] + distance * math.sin(look),
                  rng.uniform(1.6, 2.0)]
        facing = look + math.pi + rng.uniform(-1.3, 1.3)
        plate = Landmark(1, "S1-05", centre, [math.cos(facing), math.sin(facing), 0.0],
                         centre[2], 0.9, 0.3)
        uv = project(plate, body)
        if in_image(uv):
            return body, plate, uv


def planar_error(pose: PlanarPose, truth: PlanarPose) -> np.ndarray:
    return np.array([pose.x_m - truth.x_m, pose.y_m - truth.y_m,
                     math.remainder(pose.theta_rad - truth.theta_rad, 2.0 * math.pi)])


def surveyed(plate: Landmark, rng: np.random.Generator, sigma_m: float) -> Landmark:
    """``plate`` as a survey to ``sigma_m`` per axis maps it (normal: √2 σ / W per axis)."""
    sigma_n = math.sqrt(2.0) * sigma_m / plate.width_m
    normal = plate.normal + rng.normal(0.0, sigma_n, 3)
    position = plate.position_m + rng.normal(0.0, sigma_m, 3)
    return Landmark(plate.id, plate.label, position, normal / np.linalg.norm(normal),
                    position[2], plate.width_m, plate.height_m)


def measure_synthetic_accuracy(
    corner_sigma_px: float, range_lo: float = 2.0, range_hi: float = 12.0, n: int = 500,
    seed: int = 11, survey_sigma_m: float = 0.0, params: PnPParams | None = None,
) -> dict[str, float]:
    """Fix errors on ``n`` seeded roadway views (plates ``range_lo``-``range_hi`` m away)
    with corners noisy by ``corner_sigma_px``, against an exact map or one surveyed to
    ``survey_sigma_m``: the share of views that give a fix, the median and 95th-percentile
    position error [m] and the median heading error [deg] of those fixes.

    ``params`` defaults to the defaults with ``corner_sigma_px`` and the survey σ set to
    these. Runnable by hand at other settings: ``python -c "import runpy; m =
    runpy.run_path('tests/localizer/perception/test_pnp.py');
    print(m['measure_synthetic_accuracy'](0.3))"``.
    """
    rng = np.random.default_rng(seed)
    params = params or PnPParams(corner_sigma_px=corner_sigma_px,
                                 landmark_position_sigma_m=survey_sigma_m,
                                 landmark_normal_sigma_rad=None if survey_sigma_m else 0.0)
    position, heading = [], []
    for _ in range(n):
        body, plate, uv = roadway_view(rng, range_lo, range_hi)
        if survey_sigma_m:
            plate = surveyed(plate, rng, survey_sigma_m)
        prior = PlanarPose(body.x_m + rng.normal(0, 0.5), body.y_m + rng.normal(0, 0.5),
                           body.theta_rad + rng.normal(0, 0.03))
        result = solve_plate_pnp(uv + rng.normal(0.0, corner_sigma_px, uv.shape), plate,
                                 CAMERA, prior, params)
        if result.ok:
            error = planar_error(result.body_pose, body)
            position.append(math.hypot(error[0], error[1]))
            heading.append(abs(error[2]))
    return {
        "accepted": len(position) / n,
        "position_median_m": float(np.median(position)),
        "position_p95_m": float(np.percentile(position, 95)),
        "heading_median_deg": math.degrees(float(np.median(heading))),
    }


# ---------------------------------------------------------------------------------------


def test_exact_corners_give_the_body_pose_to_a_millimetre() -> None:
    rng = np.random.default_rng(1)
    for k in range(60):
        body, plate, uv = roadway_view(rng, 2.0, 20.0) if k % 2 else any_view(rng, 2.0, 20.0)
        # A prior 0.7 m and 3° off: only the IPPE branch choice may use it.
        prior = PlanarPose(body.x_m + 0.5, body.y_m - 0.5, body.theta_rad + 0.05)
        result = solve_plate_pnp(uv, plate, CAMERA, prior, EXACT_MAP, t_s=3.5)
        assert result.body_pose is not None, result.reason
        error = planar_error(result.body_pose, body)
        assert math.hypot(error[0], error[1]) < 1e-3
        assert abs(error[2]) < 1e-5
        assert result.reprojection_rms_px < 1e-6
        assert abs(result.floor_offset_m) < 1e-6 and result.tilt_rad < 1e-6
        if result.ok:
            assert result.fix.source_id == "1" and result.fix.t_s == 3.5
            assert (result.fix.x_m, result.fix.y_m) == (result.body_pose.x_m, result.body_pose.y_m)


def test_roadway_fixes_within_8_m_pass_the_default_gates() -> None:
    """Default gates (0.5 px corners, 1 cm survey): a plate up to 8 m ahead gives a fix."""
    rng = np.random.default_rng(2)
    results = [solve_plate_pnp(uv + rng.normal(0, 0.3, uv.shape), plate, CAMERA, body)
               for body, plate, uv in (roadway_view(rng, 2.0, 8.0) for _ in range(40))]
    assert sum(r.ok for r in results) >= 38, [r.reason for r in results if not r.ok]


def test_free_6dof_refinement_is_exact_too() -> None:
    rng = np.random.default_rng(3)
    free = PnPParams(floor_sigma_m=math.inf, tilt_sigma_rad=math.inf,
                     landmark_position_sigma_m=0.0, **NO_INFO_GATE)
    for _ in range(20):
        body, plate, uv = roadway_view(rng, 3.0, 12.0)
        result = solve_plate_pnp(uv, plate, CAMERA, body, free)
        assert result.ok, result.reason
        assert np.max(np.abs(planar_error(result.body_pose, body))) < 1e-6


def test_lens_distortion_is_undone_before_solving() -> None:
    distortion = np.array([-0.12, 0.05, 0.001, -0.0005, 0.0])
    camera = CameraInfo(640, 480, K, T_BODY_CAM, distortion=distortion)
    rng = np.random.default_rng(4)
    body, plate, _ = roadway_view(rng, 4.0, 8.0)
    T_cw = np.linalg.inv(camera_pose_in_map(body, camera))
    rvec = cv2.Rodrigues(T_cw[:3, :3])[0]
    distorted, _ = cv2.projectPoints(plate.corners_m(), rvec, T_cw[:3, 3], K, distortion)
    result = solve_plate_pnp(distorted.reshape(4, 2), plate, camera, body, EXACT_MAP)
    assert result.ok, result.reason
    assert np.max(np.abs(planar_error(result.body_pose, body))) < 1e-4


def _chi_square(errors: list[np.ndarray], covariances: list[np.ndarray]) -> np.ndarray:
    return np.array([e @ np.linalg.solve(c, e) for e, c in zip(errors, covariances, strict=True)])


def test_covariance_describes_the_error_of_noisy_corners() -> None:
    """0.3 px corner noise: (x, y, θ) errors are N(0, covariance), a chi-square(3) check."""
    rng = np.random.default_rng(5)
    params = PnPParams(corner_sigma_px=0.3, landmark_position_sigma_m=0.0,
                       landmark_normal_sigma_rad=0.0)
    views = [roadway_view(rng, 2.0, 12.0) for _ in range(40)]
    errors, covariances = [], []
    for body, plate, uv in views:
        for _ in range(8):
            result = solve_plate_pnp(uv + rng.normal(0, 0.3, uv.shape), plate, CAMERA, body,
                                     params)
            if result.ok:
                errors.append(planar_error(result.body_pose, body))
                covariances.append(result.fix.covariance)
    chi2 = _chi_square(errors, covariances)
    assert len(chi2) > 250
    assert 2.6 < chi2.mean() < 3.5
    assert 0.92 < np.mean(chi2 < stats.chi2(3).ppf(0.95)) < 0.98
    assert stats.kstest(chi2, stats.chi2(3).cdf).pvalue > 0.01


def test_covariance_carries_the_survey_error_of_the_map() -> None:
    """Exact corners, a map surveyed to 1 cm: the survey term alone explains the error."""
    rng = np.random.default_rng(6)
    sigma_p = 0.01
    with_survey = PnPParams(corner_sigma_px=0.05, landmark_position_sigma_m=sigma_p,
                            **NO_INFO_GATE)
    image_only = PnPParams(corner_sigma_px=0.05, landmark_position_sigma_m=0.0,
                           landmark_normal_sigma_rad=0.0, **NO_INFO_GATE)
    errors, cov_with, cov_without = [], [], []
    for _ in range(120):
        body, plate, uv = roadway_view(rng, 2.0, 12.0)
        surveyed_plate = surveyed(plate, rng, sigma_p)
        noisy = uv + rng.normal(0, 0.05, uv.shape)
        result = solve_plate_pnp(noisy, surveyed_plate, CAMERA, body, with_survey)
        assert result.ok, result.reason
        errors.append(planar_error(result.body_pose, body))
        cov_with.append(result.fix.covariance)
        cov_without.append(
            solve_plate_pnp(noisy, surveyed_plate, CAMERA, body, image_only).covariance
        )
    chi2 = _chi_square(errors, cov_with)
    assert 2.4 < chi2.mean() < 3.7
    assert stats.kstest(chi2, stats.chi2(3).cdf).pvalue > 0.01
    assert _chi_square(errors, cov_without).mean() > 30.0  # without it: far overconfident


def test_ippe_ambiguity_is_resolved_by_the_prior() -> None:
    """A near-frontal plate: noise makes IPPE rank the mirrored pose first; the prior wins."""
    free = PnPParams(floor_sigma_m=math.inf, tilt_sigma_rad=math.inf, corner_sigma_px=0.3,
                     max_floor_offset_m=10.0, max_tilt_rad=1.5, **NO_INFO_GATE)
    body = PlanarPose(10.0, 20.0, 0.3)
    cam = camera_pose_in_map(body, CAMERA)[:3, 3]
    ahead = np.array([math.cos(0.3), math.sin(0.3), 0.0])
    facing = 0.3 + math.pi + math.radians(12.0)
    centre = cam + 7.0 * ahead + np.array([0.0, 0.0, -0.2])
    plate = Landmark(1, "S1-05", centre, [math.cos(facing), math.sin(facing), 0.0],
                     centre[2], 1.14, 0.3)
    uv = project(plate, body)
    rng = np.random.default_rng(7)
    object_points = plate_object_points(plate)

    def ippe_body_poses(corners: np.ndarray) -> list[np.ndarray]:
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(object_points, corners, K, None,
                                                 flags=cv2.SOLVEPNP_IPPE)
        poses = []
        for rvec, tvec in zip(rvecs, tvecs, strict=True):
            T_cp = np.eye(4)
            T_cp[:3, :3] = cv2.Rodrigues(rvec)[0]
            T_cp[:3, 3] = tvec.ravel()
            poses.append(T_world_plate(plate) @ np.linalg.inv(T_cp) @ np.linalg.inv(T_BODY_CAM))
        return poses

    def off(T_wb: np.ndarray) -> float:
        return math.hypot(T_wb[0, 3] - body.x_m, T_wb[1, 3] - body.y_m)

    for _ in range(300):  # noise for which IPPE ranks the mirror first, the truth second
        noisy = uv + rng.normal(0.0, 0.3, uv.shape)
        first, second = ippe_body_poses(noisy)
        if off(first) > 1.0 and off(second) < 0.3:
            mirrored = PlanarPose(first[0, 3], first[1, 3], math.atan2(first[1, 0], first[0, 0]))
            break
    else:
        pytest.fail("no noise draw made IPPE prefer the mirrored pose")
    near_truth = PlanarPose(body.x_m + 0.4, body.y_m - 0.3, body.theta_rad - 0.04)
    good = solve_plate_pnp(noisy, plate, CAMERA, near_truth, free)
    assert good.n_solutions == 2 and good.chosen_solution == 1
    assert math.hypot(*planar_error(good.body_pose, body)[:2]) < 0.6
    fooled = solve_plate_pnp(noisy, plate, CAMERA, mirrored, free)
    assert fooled.chosen_solution == 0
    assert math.hypot(*planar_error(fooled.body_pose, body)[:2]) > 2.0
    # Without a prior the level floor decides, and the mirror is tilted: the right branch.
    assert solve_plate_pnp(noisy, plate, CAMERA, None, free).chosen_solution == 1
    # A view this ambiguous says too little about the heading: the default gates give no
    # fix whichever branch the prior picks.
    for prior in (near_truth, mirrored):
        assert solve_plate_pnp(noisy, plate, CAMERA, prior).reason == "uninformative"


def test_wrong_mounting_height_is_rejected() -> None:
    """The map puts the plate 0.4 m higher than it hangs: the body cannot be on the floor.

    Within 6 m the four corners pin the height well enough to tell (farther, one plate
    cannot: a tilt of the body explains it, and leaves the planar pose nearly right).
    """
    rng = np.random.default_rng(8)
    precise = PnPParams(corner_sigma_px=0.5)  # the corners here are good to 0.3 px
    for _ in range(20):
        body, plate, uv = roadway_view(rng, 2.5, 6.0)
        wrong = Landmark(1, plate.label, plate.position_m + np.array([0.0, 0.0, 0.4]), plate.normal,
                         plate.mounting_height_m + 0.4, plate.width_m, plate.height_m)
        result = solve_plate_pnp(uv, wrong, CAMERA, body, precise)
        assert not result.ok
        assert result.reason in ("inconsistent", "floor_offset", "tilt", "reprojection")
        assert solve_plate_pnp(uv, plate, CAMERA, body, precise).ok  # the right height passes


def test_wrong_height_in_free_6dof_mode_is_caught_by_the_floor_gate() -> None:
    free = PnPParams(floor_sigma_m=math.inf, tilt_sigma_rad=math.inf, **NO_INFO_GATE)
    rng = np.random.default_rng(9)
    body, plate, uv = roadway_view(rng, 4.0, 6.0)
    wrong = Landmark(1, plate.label, plate.position_m, plate.normal,
                     plate.mounting_height_m - 0.5, plate.width_m, plate.height_m)
    result = solve_plate_pnp(uv, wrong, CAMERA, body, free)
    assert result.reason == "floor_offset"
    assert result.floor_offset_m == pytest.approx(-0.5, abs=1e-6)


def test_far_plate_is_rejected_by_range() -> None:
    body = PlanarPose(0.0, 0.0, 0.0)
    cam = camera_pose_in_map(body, CAMERA)[:3, 3]
    centre = cam + np.array([30.0, 0.0, -0.3])
    plate = Landmark(1, "JUNCTION J1", centre, [-1.0, 0.0, 0.0], 1.7, 1.8, 0.6)
    result = solve_plate_pnp(project(plate, body), plate, CAMERA, body)
    assert result.reason == "range"
    assert result.range_m == pytest.approx(30.0, abs=0.01)


def test_far_head_on_plate_is_rejected_as_uninformative() -> None:
    """12 m, head-on: the heading is known to degrees, the position to a metre: no fix."""
    body = PlanarPose(0.0, 0.0, 0.0)
    cam = camera_pose_in_map(body, CAMERA)[:3, 3]
    plate = Landmark(1, "S1-05", cam + np.array([12.0, 0.5, -0.2]), [-1.0, 0.0, 0.0], 1.8, 0.9, 0.3)
    result = solve_plate_pnp(project(plate, body), plate, CAMERA, body)
    assert result.reason == "uninformative"
    assert math.sqrt(result.covariance[2, 2]) > PnPParams().max_heading_sigma_rad


@pytest.mark.parametrize("bad", ["corners", "K", "T_body_cam"])
def test_non_finite_input_is_rejected(bad: str) -> None:
    rng = np.random.default_rng(10)
    body, plate, uv = roadway_view(rng, 4.0, 8.0)
    K_bad, T_bad = K.copy(), T_BODY_CAM.copy()
    if bad == "corners":
        uv = uv.copy()
        uv[2, 1] = np.nan
    elif bad == "K":
        K_bad[0, 0] = np.inf
    else:
        T_bad[0, 3] = np.nan
    result = solve_plate_pnp(uv, plate, CameraInfo(640, 480, K_bad, T_bad), body)
    assert not result.ok and result.reason == "non_finite_input"


def test_wrong_shapes_raise_input_error() -> None:
    plate = Landmark(1, "S1-05", [5.0, 2.0, 1.8], [0.0, -1.0, 0.0], 1.8, 0.9, 0.3)
    with pytest.raises(InputError, match=r"corners_px must have shape \(4, 2\)"):
        solve_plate_pnp(np.zeros((3, 2)), plate, CAMERA)
    with pytest.raises(InputError, match="camera K must be 3x3"):
        solve_plate_pnp(np.zeros((4, 2)), plate, CameraInfo(640, 480, np.eye(2), T_BODY_CAM))


def test_degenerate_corners_give_no_fix() -> None:
    plate = Landmark(1, "S1-05", [5.0, 2.0, 1.8], [0.0, -1.0, 0.0], 1.8, 0.9, 0.3)
    collapsed = np.full((4, 2), 300.0)
    assert not solve_plate_pnp(collapsed, plate, CAMERA, PlanarPose(0.0, 0.0, 0.0)).ok


def test_synthetic_accuracy_regression() -> None:
    """At 0.3 px corner noise, plates 2-12 m away and an exact map, over 90 % of views
    give a fix, with median position error under 0.12 m, 95th percentile under 0.45 m
    and median heading error under 0.3°: bounds on the whole error distribution of
    the solver and its gates, which catch a change to either that degrades the fixes."""
    figures = measure_synthetic_accuracy(0.3, n=150)
    assert figures["accepted"] > 0.9
    assert figures["position_median_m"] < 0.12
    assert figures["position_p95_m"] < 0.45
    assert figures["heading_median_deg"] < 0.3


@pytest.mark.parametrize(
    ("field", "value"),
    [("corner_sigma_px", 0.0), ("orientation_weight", -0.5), ("max_range_m", 0.5),
     ("max_tilt_rad", 2.0), ("landmark_position_sigma_m", -0.01), ("max_iterations", 0)],
)
def test_params_reject_nonsense(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        PnPParams(**{field: value})
