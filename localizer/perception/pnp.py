"""Pose from one sign plate: PnP with the prior map's plate (seed Appendix B.2).

2D-3D pairs: the four plate corners in the image (TL, TR, BR, BL as read) and the same
corners of the matched landmark (:meth:`localizer.map.Landmark.corners_m`), expressed in
the plate's own frame (x right, y up, z = normal, origin at the plate centre) so the
numbers stay small whatever the map's coordinates.

1. **Initial pose**: ``cv2.solvePnPGeneric`` with ``SOLVEPNP_IPPE``, which returns *both*
   poses a planar target allows (the plate can be tilted either way about a line in its
   plane). ``SOLVEPNP_IPPE_SQUARE`` assumes a square and is wrong for these rectangles.
   The ambiguity is resolved by the prior, and only there: the solution whose plate
   normal in the camera frame is nearer the one predicted from the prior pose (level body
   on the floor at the prior heading) wins; with no prior, the one that leaves the body
   more level. A solution whose reprojection error fails the gate loses to one that
   passes.
2. **Refinement** (seed B.2) over the 6-DoF body pose, with scipy's ``least_squares``:

       Σ_j ‖p_j − π(R, t, K, P_j)‖² + λ ‖n_cam − R n_i‖²
         + σ_px² [((z − z_floor) / σ_floor)² + (roll / σ_tilt)² + (pitch / σ_tilt)²]

   *Reading of n_cam*: the paper does not say where it comes from. Here it is the plate
   normal *measured* in the camera frame, that of the chosen IPPE solution, and R n_i the
   normal the solved pose predicts (the normal predicted from the prior pose would leak
   the prior into the fix, which must stay independent of the estimate it corrects). The
   first term
   is in pixels, the second unitless, so with corner noise σ_px it acts as a normal prior
   of angular width σ_px / √λ (≈ 0.7 rad at σ_px = 0.5 px, λ = 0.5) around the IPPE
   normal: weak on purpose, it keeps the optimizer on the chosen branch.
   *The floor term* is this implementation's addition (the landmark's mounting height is
   in the map for it): the vehicle stands on the floor, so the body origin is at the
   floor height under the plate (landmark z − mounting height; a locally flat floor is
   assumed) and level, up to σ_floor and σ_tilt. A single oblique plate 10 m away pins a
   free 6-DoF pose poorly (height and tilt trade against range and heading); on the floor
   the same four corners give a more precise planar pose and a covariance that holds up
   (docs/method.md#pnp). Set both sigmas to ``math.inf`` for the paper's free 6-DoF
   refinement.
3. **Camera → body**: the camera pose is T_world_body · T_body_cam (``CameraInfo.T_body_cam``
   maps camera to body coordinates); the output is the planar pose (x, y, θ) of the body.
4. **Covariance**: σ_px² (JᵀJ)⁻¹ over the six body-pose parameters at the optimum (J of
   the weighted residuals above), plus the landmark's survey error (centre σ_p, normal
   σ_n) carried through the optimum by the implicit function theorem, marginalized to
   (x, y, θ). The survey term matters: a plate's orientation known to 0.7° moves a fix
   taken 10 m away by 12 cm, more than 0.3 px of corner noise does.
5. **Gates** (a wrong fix is worse than none): finite input and output, RMS reprojection
   error, camera-to-plate range, consistency of corners, landmark and floor (the cost at
   the optimum against the corner noise, a χ² test, and the solved body height and tilt:
   what a wrong landmark, a wrong mounting height or bad corners violate), and how much
   the fix says (position and heading σ: a small plate seen head-on from far away fixes
   the heading to several degrees, which at 10 m is a metre of position).

Undistortion: corners are undistorted with ``CameraInfo.distortion`` first, so the rest
works on an ideal pinhole with K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from localizer.errors import InputError
from localizer.map import Landmark
from localizer.perception.matching import PlanarPose, camera_pose_in_map
from localizer.types import CameraInfo, FloatArray, PoseFix

# Body-pose parameters of the refinement: offsets from the initial pose.
_X, _Y, _Z, _ROLL, _PITCH, _YAW = range(6)
_PLANAR = [_X, _Y, _YAW]


def _require(obj: object, name: str, ok: bool, rule: str) -> None:
    if not ok:
        raise ValueError(f"{type(obj).__name__}.{name} = {getattr(obj, name)!r}: must be {rule}")


@dataclass(frozen=True, slots=True)
class PnPParams:
    """PnP refinement and gates (seed Appendix B.2). "here" marks values the paper omits."""

    orientation_weight: float = 0.5  # [px²] λ of the orientation term; seed Table A2
    # [px] 1-σ corner noise: weights the floor prior, scales the covariance; an observation's
    # own corner σ replaces it (SignObservation.corner_sigma_px); here
    corner_sigma_px: float = 1.0
    # [m] body height above the floor under the plate, 1 σ (floor unevenness, tyres); inf
    # = free 6-DoF pose; here
    floor_sigma_m: float = 0.03
    # [rad] body roll and pitch, 1 σ (a roadway floor is near level); inf = free; here
    tilt_sigma_rad: float = math.radians(1.0)
    # [m] survey error of a landmark's centre, per axis, 1 σ: enters the covariance. The
    # seed's map comes from laser scanning, "cm level" (seed 2.3.2); here
    landmark_position_sigma_m: float = 0.01
    # [rad] survey error of its orientation, per axis, 1 σ; None = √2 σ_p / W, a plane fitted
    # through two edges W apart each known to σ_p (0.7° for a 1.14 m plate at 1 cm). At
    # range r it moves the fix by about r · σ_n: a 1 m plate, 0.7° and 10 m make 12 cm; here
    landmark_normal_sigma_rad: float | None = None
    max_reprojection_rms_px: float = 2.0  # [px] RMS corner residual accepted; here
    # [-] cost at the optimum / σ_px² accepted: corners, landmark and floor must agree to
    # within the corner noise (χ² of 5 degrees of freedom: 99.9 % below 20.5). Catches a
    # wrong mounting height that the soft floor prior would otherwise absorb as a tilt; here
    max_chi2: float = 25.0
    min_range_m: float = 1.0  # [m] camera-to-plate range, lower bound; here
    max_range_m: float = 25.0  # [m] upper bound: the range of the sign-image generator; here
    max_floor_offset_m: float = 0.15  # [m] |body z − floor z| accepted (5 σ_floor); here
    max_tilt_rad: float = math.radians(5.0)  # [rad] body z from vertical accepted; here
    # [m] largest position σ (major axis, survey error included) of a fix worth giving. The
    # localizers weigh fixes by their covariance, so a 1 m fix still helps after a few
    # hundred metres of dead reckoning (metres of drift); beyond it a fix is noise; here
    max_position_sigma_m: float = 1.0
    max_heading_sigma_rad: float = math.radians(5.0)  # [rad] likewise for the heading; here
    max_iterations: int = 50  # [-] least-squares function evaluations per parameter; here

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and f.name not in ("floor_sigma_m", "tilt_sigma_rad"):
                _require(self, f.name, math.isfinite(value), "finite")
        _require(self, "landmark_position_sigma_m", self.landmark_position_sigma_m >= 0.0, ">= 0")
        if self.landmark_normal_sigma_rad is not None:
            _require(self, "landmark_normal_sigma_rad", 0.0 <= self.landmark_normal_sigma_rad
                     < 0.5, "in [0, 0.5) or None")
        for name in ("corner_sigma_px", "floor_sigma_m", "tilt_sigma_rad",
                     "max_reprojection_rms_px", "min_range_m", "max_floor_offset_m",
                     "max_tilt_rad", "max_position_sigma_m", "max_heading_sigma_rad"):
            _require(self, name, getattr(self, name) > 0.0, "> 0 (inf allowed for sigmas)")
        _require(self, "orientation_weight", self.orientation_weight >= 0.0, ">= 0")
        _require(self, "max_range_m", self.max_range_m > self.min_range_m, "> min_range_m")
        _require(self, "max_tilt_rad", self.max_tilt_rad < math.pi / 2, "< pi/2")
        _require(self, "max_iterations", self.max_iterations >= 1, ">= 1")


@dataclass(frozen=True, slots=True, eq=False)
class PnPResult:
    """A plate PnP solution with its diagnostics; ``fix`` is None when a gate rejected it.

    ``reason`` is "" for an accepted fix, else: "non_finite_input", "no_solution",
    "non_finite_output", "range", "reprojection" (RMS error above the gate),
    "inconsistent" (corners, landmark and floor disagree beyond the corner noise: the cost
    at the optimum, in σ_px², exceeds ``max_chi2``),
    "floor_offset" (body not on the floor under the plate), "tilt" (body not level),
    "uninformative" (position or heading σ above the gate). Diagnostics are NaN where the
    solver never got that far; ``covariance`` and ``body_pose`` are filled in for rejected
    solutions too when they exist.
    """

    fix: PoseFix | None
    reason: str
    body_pose: PlanarPose | None = None
    covariance: FloatArray | None = None  # (3, 3) over (x [m], y [m], θ [rad])
    T_world_body: FloatArray | None = None  # (4, 4) full body pose, map frame
    reprojection_rms_px: float = math.nan
    chi2: float = math.nan  # cost at the optimum / σ_px² (≈ χ², 5 degrees of freedom)
    range_m: float = math.nan  # camera to plate centre
    floor_offset_m: float = math.nan  # body z − (landmark z − mounting height)
    tilt_rad: float = math.nan  # body z axis from vertical
    n_solutions: int = 0  # IPPE solutions (2 for a generic view)
    chosen_solution: int = -1  # index of the IPPE solution refined

    @property
    def ok(self) -> bool:
        return self.fix is not None


def plate_object_points(landmark: Landmark) -> FloatArray:
    """(4, 3) corners in the plate frame (x right, y up, z normal): TL, TR, BR, BL."""
    w, h = 0.5 * landmark.width_m, 0.5 * landmark.height_m
    return np.array([[-w, h, 0.0], [w, h, 0.0], [w, -h, 0.0], [-w, -h, 0.0]])


def T_world_plate(landmark: Landmark) -> FloatArray:
    """4×4 plate frame → map frame (columns right, up, normal; origin the plate centre)."""
    right, up, normal = landmark.plate_frame()
    T = np.eye(4)
    T[:3, :3] = np.column_stack([right, up, normal])
    T[:3, 3] = landmark.position_m
    return T


def _inverse(T: FloatArray) -> FloatArray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _project(K: FloatArray, T_cam_plate: FloatArray, points: FloatArray) -> FloatArray:
    p_cam = points @ T_cam_plate[:3, :3].T + T_cam_plate[:3, 3]
    uvw = p_cam @ K.T
    return uvw[:, :2] / uvw[:, 2:3]


def _rms(K: FloatArray, T_cam_plate: FloatArray, points: FloatArray, corners: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.sum((_project(K, T_cam_plate, points) - corners) ** 2,
                                        axis=1))))


def _tilt(T_world_body: FloatArray) -> float:
    return math.acos(min(1.0, max(-1.0, float(T_world_body[2, 2]))))


def _rotation_zyx(roll: float, pitch: float, yaw: float) -> FloatArray:
    """Rz(yaw) Ry(pitch) Rx(roll), written out (this runs in the optimizer's inner loop)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _body_pose(pose: FloatArray) -> FloatArray:
    """4×4 body → map of (x, y, z, roll, pitch, yaw): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    T = np.eye(4)
    T[:3, :3] = _rotation_zyx(pose[_ROLL], pose[_PITCH], pose[_YAW])
    T[:3, 3] = pose[:3]
    return T


def _pose_of(T_world_body: FloatArray) -> FloatArray:
    yaw, pitch, roll = Rotation.from_matrix(T_world_body[:3, :3]).as_euler("ZYX")
    return np.array([*T_world_body[:3, 3], roll, pitch, yaw])


def _check_inputs(
    corners_px: object, camera: CameraInfo
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    corners = np.asarray(corners_px, dtype=float)
    if corners.shape != (4, 2):
        raise InputError(f"corners_px must have shape (4, 2) (TL, TR, BR, BL), got {corners.shape}")
    K = np.asarray(camera.K, dtype=float)
    T_body_cam = np.asarray(camera.T_body_cam, dtype=float)
    if K.shape != (3, 3) or T_body_cam.shape != (4, 4):
        raise InputError(
            f"camera K must be 3x3 and T_body_cam 4x4, got {K.shape} and {T_body_cam.shape}"
        )
    distortion = np.asarray(camera.distortion, dtype=float).ravel()
    return corners, K, T_body_cam, distortion


def solve_plate_pnp(
    corners_px: FloatArray,
    landmark: Landmark,
    camera: CameraInfo,
    prior: PlanarPose | None = None,
    params: PnPParams = PnPParams(),
    t_s: float = math.nan,
) -> PnPResult:
    """Body pose from one plate's four corners and its surveyed landmark (seed B.2).

    ``corners_px`` (4, 2) TL, TR, BR, BL as read, in pixels of ``camera``. ``prior`` (the
    current pose estimate) resolves the IPPE ambiguity, and does nothing else; without
    it, the level-floor constraint does. Returns a :class:`PnPResult` whose ``fix`` (source_id =
    the landmark id) is None when a gate failed. Raises :class:`InputError` for arrays of
    the wrong shape.
    """
    corners, K, T_body_cam, distortion = _check_inputs(corners_px, camera)
    if not all(np.all(np.isfinite(a)) for a in (corners, K, T_body_cam, distortion)):
        return PnPResult(None, "non_finite_input")
    if np.any(distortion != 0.0):
        corners = cv2.undistortPoints(corners.reshape(-1, 1, 2), K, distortion, P=K).reshape(4, 2)
    objects = plate_object_points(landmark)
    T_wp = T_world_plate(landmark)
    T_cam_body = _inverse(T_body_cam)
    floor_z = float(landmark.position_m[2] - landmark.mounting_height_m)

    # 1. IPPE: both planar solutions (T_cam_plate).
    try:
        n_found, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            objects, corners, K, None, flags=cv2.SOLVEPNP_IPPE
        )
    except cv2.error:
        n_found = 0
    if not n_found:
        return PnPResult(None, "no_solution")

    n_cam_prior = None  # plate normal in the camera frame predicted from the prior: R_cw n_i
    if prior is not None:
        n_cam_prior = camera_pose_in_map(prior, camera)[:3, :3].T @ landmark.plate_frame()[2]
    candidates = []
    for k in range(n_found):
        T_cp = np.eye(4)
        T_cp[:3, :3] = cv2.Rodrigues(np.asarray(rvecs[k], dtype=float))[0]
        T_cp[:3, 3] = np.ravel(tvecs[k])
        if not np.all(np.isfinite(T_cp)) or T_cp[2, 3] <= 0.0:
            continue
        # T_world_body = T_world_plate · T_cam_plate⁻¹ · T_body_cam⁻¹               (B.2, 4)
        T_wb = T_wp @ _inverse(T_cp) @ T_cam_body
        fails_gate = _rms(K, T_cp, objects, corners) > params.max_reprojection_rms_px
        if n_cam_prior is not None:
            disagreement = math.acos(min(1.0, float(T_cp[:3, 2] @ n_cam_prior)))
        else:
            disagreement = _tilt(T_wb)
        candidates.append((fails_gate, disagreement, k, T_cp, T_wb))
    if not candidates:
        return PnPResult(None, "non_finite_output", n_solutions=n_found)
    _, _, chosen, T_cp0, T_wb0 = min(candidates, key=lambda c: (c[0], c[1]))
    n_cam = T_cp0[:3, 2]  # the plate normal measured in the camera frame (module docstring)

    # 2. Refinement over the body pose, started on the floor when the floor prior holds.
    start = _pose_of(T_wb0)
    if math.isfinite(params.floor_sigma_m):
        start[_Z] = floor_z
    if math.isfinite(params.tilt_sigma_rad):
        start[_ROLL] = start[_PITCH] = 0.0
    survey_sigmas = np.array([params.landmark_position_sigma_m] * 3 + [
        params.landmark_normal_sigma_rad if params.landmark_normal_sigma_rad is not None
        else math.sqrt(2.0) * params.landmark_position_sigma_m / landmark.width_m] * 2)
    pose, cov6, chi2 = _refine(start, floor_z, n_cam, K, T_body_cam, T_wp, objects, corners,
                               params, survey_sigmas)
    if pose is None:
        return PnPResult(None, "non_finite_output", n_solutions=n_found, chosen_solution=chosen)

    # 3. Camera → body, planar pose and its covariance (marginal of x, y, yaw).
    T_wb = _body_pose(pose)
    T_cp = _inverse(T_wb @ T_body_cam) @ T_wp
    covariance = None if cov6 is None else cov6[np.ix_(_PLANAR, _PLANAR)]
    body = PlanarPose(float(pose[_X]), float(pose[_Y]),
                      math.remainder(float(pose[_YAW]), 2.0 * math.pi))
    rms = _rms(K, T_cp, objects, corners)
    range_m = float(np.linalg.norm(T_cp[:3, 3]))
    floor_offset = float(pose[_Z] - floor_z)
    tilt = _tilt(T_wb)

    # 4. Gates.
    if covariance is None or T_cp[2, 3] <= 0.0:
        reason = "non_finite_output"
    elif not params.min_range_m <= range_m <= params.max_range_m:
        reason = "range"
    elif rms > params.max_reprojection_rms_px:
        reason = "reprojection"
    elif chi2 > params.max_chi2:
        reason = "inconsistent"
    elif abs(floor_offset) > params.max_floor_offset_m:
        reason = "floor_offset"
    elif tilt > params.max_tilt_rad:
        reason = "tilt"
    elif (math.sqrt(float(np.linalg.eigvalsh(covariance[:2, :2])[-1]))
          > params.max_position_sigma_m
          or math.sqrt(covariance[2, 2]) > params.max_heading_sigma_rad):
        reason = "uninformative"
    else:
        reason = ""
    fix = None
    if not reason and covariance is not None:  # (the first gate ensures the latter)
        covariance.setflags(write=False)
        fix = PoseFix(
            t_s=float(t_s), x_m=body.x_m, y_m=body.y_m, theta_rad=body.theta_rad,
            covariance=covariance, source_id=str(landmark.id),
        )
    return PnPResult(
        fix, reason, body_pose=body, covariance=covariance, T_world_body=T_wb,
        reprojection_rms_px=rms, chi2=chi2, range_m=range_m, floor_offset_m=floor_offset,
        tilt_rad=tilt, n_solutions=n_found, chosen_solution=chosen,
    )


def _refine(
    start: FloatArray, floor_z: float, n_cam: FloatArray, K: FloatArray, T_body_cam: FloatArray,
    T_wp: FloatArray, objects: FloatArray, corners: FloatArray, params: PnPParams,
    survey_sigmas: FloatArray,
) -> tuple[FloatArray | None, FloatArray | None, float]:
    """Seed B.2 refinement (plus the floor prior) over the body pose offsets from ``start``.

    Returns the optimal (x, y, z, roll, pitch, yaw), its covariance (None where J is
    rank-deficient, e.g. a free 6-DoF pose that the data do not pin): σ_px² (JᵀJ)⁻¹ from
    the corner noise, plus the landmark's survey error carried through the optimum,
    A Σ_s Aᵀ with A = −(JᵀJ)⁻¹ Jᵀ ∂r/∂s (implicit function theorem), s = (plate shift
    (3), plate turn about its up and its right axis (2)) of standard deviations
    ``survey_sigmas``, and the cost at the optimum in units of σ_px² (a chi-square
    statistic of about 8 + 3 − 6 = 5 degrees of freedom when all agrees). A turn about the
    normal is not in the survey model: a map plate's up is the world's up, so the map
    cannot be wrong that way.
    """
    sqrt_lambda = math.sqrt(params.orientation_weight)
    # Floor prior rows in pixel units: σ_px · deviation / σ (zero weight when σ = inf).
    prior_scale = params.corner_sigma_px * np.array(
        [1.0 / params.floor_sigma_m, 1.0 / params.tilt_sigma_rad, 1.0 / params.tilt_sigma_rad]
    )
    R_bc, t_bc = T_body_cam[:3, :3], T_body_cam[:3, 3]
    centre_world = T_wp[:3, 3]
    offsets_world = objects @ T_wp[:3, :3].T  # corners about the centre (map axes)
    right_world, up_world, normal_world = T_wp[:3, 0], T_wp[:3, 1], T_wp[:3, 2]

    def residuals_of(delta: FloatArray, survey: FloatArray) -> FloatArray:
        pose = start + delta  # offsets keep the parameters near zero whatever the map's x, y
        R_wb = _rotation_zyx(pose[_ROLL], pose[_PITCH], pose[_YAW])
        R_wc = R_wb @ R_bc  # camera pose = body pose · T_body_cam                 (B.2, 4)
        t_wc = R_wb @ t_bc + pose[:3]
        corners_world, normal = centre_world + offsets_world, normal_world
        if survey.any():  # the plate shifted by survey[:3], turned about its up and right
            turn = Rotation.from_rotvec(survey[3] * up_world + survey[4] * right_world)
            corners_world = centre_world + survey[:3] + turn.apply(offsets_world)
            normal = turn.apply(normal_world)
        p_cam = (corners_world - t_wc) @ R_wc  # rows: R_wc^T (P_w − t_wc)
        uvw = p_cam @ K.T
        reprojection = (uvw[:, :2] / uvw[:, 2:3] - corners).ravel()  # [px]
        # √λ (n_cam − R n_i), R the solved world → camera rotation                  (B.2)
        orientation = sqrt_lambda * (n_cam - normal @ R_wc)
        floor = prior_scale * np.array([pose[_Z] - floor_z, pose[_ROLL], pose[_PITCH]])
        return np.concatenate([reprojection, orientation, floor])

    no_survey = np.zeros(5)
    with np.errstate(all="ignore"):
        solution = least_squares(lambda d: residuals_of(d, no_survey), np.zeros(6), method="lm",
                                 x_scale="jac", max_nfev=params.max_iterations * 6)
    if not (np.all(np.isfinite(solution.x)) and np.all(np.isfinite(solution.jac))):
        return None, None, math.nan
    pose = start + solution.x
    chi2 = float(np.sum(solution.fun**2)) / params.corner_sigma_px**2
    J = solution.jac
    JtJ = J.T @ J
    if np.linalg.cond(JtJ) > 1e14:
        return pose, None, chi2
    JtJ_inv = np.linalg.inv(JtJ)
    covariance = params.corner_sigma_px**2 * JtJ_inv
    if np.any(survey_sigmas > 0.0):
        J_survey = np.empty((J.shape[0], 5))
        for k in range(5):  # ∂r/∂s by central differences
            step = np.zeros(5)
            step[k] = 1e-6
            J_survey[:, k] = (residuals_of(solution.x, step)
                              - residuals_of(solution.x, -step)) / 2e-6
        A = -JtJ_inv @ J.T @ J_survey
        covariance = covariance + (A * survey_sigmas**2) @ A.T
    covariance = 0.5 * (covariance + covariance.T)
    if not np.all(np.isfinite(covariance)) or np.any(np.linalg.eigvalsh(covariance) <= 0.0):
        return pose, None, chi2
    return pose, covariance, chi2
