"""Joint likelihood landmark matching (seed Appendix B.1): pure numpy.

Which surveyed sign is this observation? Every landmark of the prior map that the camera
could be seeing from the prior pose gets the joint score of seed Appendix B.1,

    score_i = α · s_text,i + (1 − α) · exp(−d_space,i² / (2 σ_d²)),          (B.1, step 3)

and the best one wins only if it is strong (score ≥ ``min_score``), reads like the
observation (s_text ≥ ``min_text_similarity``) and clearly beats the runner-up
(best − second ≥ ``min_margin``). A wrong sign moves the pose fix by tens of metres, a
rejected one costs a single correction: when in doubt, reject.

**Text term** (B.1, step 1). s_text = e_obs · e_i / (‖e_obs‖ ‖e_i‖), the cosine of two
text embeddings. The paper fine-tunes BERT on signage; sign codes are short strings
(``K1+050``, ``S1-05``) with no word semantics for BERT to capture, where the one thing that
matters is how many characters agree in place, so the embedding here is a bag of
character 1- to 3-grams with boundary markers (``^S1``, ``05$``): exact, cheap, offline,
and it ranks one-character OCR confusions (``S1-05`` / ``S1-06``: ≈ 0.7) far above
unrelated codes (≈ 0.2).

**Spatial term** (B.1, step 2). The paper writes d_space = ‖(x_pc, y_pc) − (x_i, y_i)‖ +
κ · angle_diff(θ_pc, θ_{n_i}) with (x_pc, y_pc, θ_pc) the CAN packet's peak pose. Read
literally, that is the vehicle-to-sign distance (2–25 m for a visible sign), and
exp(−d² / (2 · 1.5²)) would vanish for every sign the camera can read; and the vehicle
heading differs from a wall plate's normal by about ±90° for every plate. What σ_d = 1.5 m
("accounting for pose estimation accuracy") can only mean is the disagreement between the
sign *as observed from the prior pose* and the sign *as mapped*. So here:

* (x_pc, y_pc) is the plate centre located from the prior pose and the image: each
  vertical plate edge, of known height H_i and vertical in the world, is triangulated
  from its two corner rays (:func:`observed_plate_in_map`);
* θ_pc is the yaw of the direction the observed plate faces, which is the direction the
  camera looks *against*: the corners are given as read, so the camera sees the printed
  front, and the observed facing is n = right × up of the triangulated plate;
* θ_{n_i} is the yaw of the mapped normal (into the roadway).

Then a prior pose off by δ gives d_space ≈ δ (plus range × heading error), a plate on the
opposite wall costs κ · π ≈ 2.5 m, and σ_d means what the table says. κ converts radians
to metres (κ = 0.8 m/rad, seed Table A2).

**Geometric plausibility** gates the candidates before scoring: seen from the prior pose
the landmark must lie in front of the camera, within ``max_range_m``, project inside the
image (with a margin for prior error), and the camera must be on the printed side of the
plate (the plate is visible only if the camera looks against its normal).

Frames: map ENU, body x forward / y left / z up on the floor (z = 0 at the wheels),
camera OpenCV; ``CameraInfo.T_body_cam`` maps camera to body coordinates.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, fields

import numpy as np

from localizer.map import Landmark, PriorMap
from localizer.perception.types import SignObservation
from localizer.types import CameraInfo, FloatArray, wrap_angle

_WORLD_UP = np.array([0.0, 0.0, 1.0])


def _require(obj: object, name: str, ok: bool, rule: str) -> None:
    if not ok:
        raise ValueError(f"{type(obj).__name__}.{name} = {getattr(obj, name)!r}: must be {rule}")


@dataclass(frozen=True, slots=True)
class MatchingParams:
    """Joint likelihood matching (seed Appendix B.1). "here" marks values the paper omits."""

    alpha: float = 0.6  # [-] text vs spatial weight α; seed Table A2 (stable 0.55-0.65)
    sigma_d_m: float = 1.5  # [m] spatial tolerance σ_d; seed Table A2
    kappa_m_per_rad: float = 0.8  # [m/rad] heading-error weight κ in d_space; seed Table A2
    ngram_min: int = 1  # [chars] shortest character n-gram of the text embedding; here
    ngram_max: int = 3  # [chars] longest n-gram (codes are 5-10 characters); here
    # [-] weakest joint score accepted. 0.75 = an exact text needs d_space <= 2.1 m, a
    # one-character look-alike (s_text ~ 0.7) needs d_space <= 0.9 m; here
    min_score: float = 0.75
    # [-] best minus second-best score below this is ambiguous and rejected; here
    min_margin: float = 0.1
    # [-] the winner must also read like the observation: the spatial term alone never
    # names a sign (an unrelated code scores ~0.2); here
    min_text_similarity: float = 0.5
    # [-] only observations the domain dictionary accepted are matched: a read that is in
    # no dictionary (or equally near two texts) carries no reliable identity; here
    require_dictionary_text: bool = True
    min_range_m: float = 0.5  # [m] plausible camera-to-plate distance, lower bound; here
    # [m] upper bound: the PnP range gate (25 m) plus room for prior-pose error; here
    max_range_m: float = 30.0
    # [-] the landmark projected from the prior may fall this fraction of the image size
    # outside the image (prior heading error at short range moves it far); here
    image_margin_fraction: float = 0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float):
                _require(self, f.name, math.isfinite(value), "finite")
        _require(self, "alpha", 0.0 <= self.alpha <= 1.0, "in [0, 1]")
        for name in ("sigma_d_m", "min_range_m"):
            _require(self, name, getattr(self, name) > 0.0, "> 0")
        for name in ("kappa_m_per_rad", "image_margin_fraction"):
            _require(self, name, getattr(self, name) >= 0.0, ">= 0")
        _require(self, "ngram_min", self.ngram_min >= 1, ">= 1")
        _require(self, "ngram_max", self.ngram_max >= self.ngram_min, ">= ngram_min")
        _require(self, "min_score", 0.0 <= self.min_score <= 1.0, "in [0, 1]")
        _require(self, "min_margin", 0.0 <= self.min_margin <= 1.0, "in [0, 1]")
        _require(self, "min_text_similarity", 0.0 <= self.min_text_similarity <= 1.0,
                 "in [0, 1]")
        _require(self, "max_range_m", self.max_range_m > self.min_range_m, "> min_range_m")


@dataclass(frozen=True, slots=True)
class PlanarPose:
    """A planar body pose in the map frame: the prior (CAN peak) or a solved fix."""

    x_m: float
    y_m: float
    theta_rad: float  # heading of body x, counter-clockwise from map x (east)

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "theta_rad"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"PlanarPose.{name} must be finite, got {getattr(self, name)}")

    def T_world_body(self) -> FloatArray:
        """4×4 body → map transform of a level body standing on the floor (z = 0)."""
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        T = np.eye(4)
        T[:2, :2] = [[c, -s], [s, c]]
        T[0, 3], T[1, 3] = self.x_m, self.y_m
        return T


def camera_pose_in_map(prior: PlanarPose, camera: CameraInfo) -> FloatArray:
    """4×4 camera → map transform of the camera on a level body at ``prior``."""
    return prior.T_world_body() @ np.asarray(camera.T_body_cam, dtype=float)


# ---------------------------------------------------------------------------------------
# Text term: character n-gram embedding (seed Appendix B.1, step 1)


def normalize_text(text: str) -> str:
    """Upper case, runs of white space collapsed to one blank: how sign texts compare."""
    return " ".join(text.upper().split())


def ngram_counts(text: str, n_min: int = 1, n_max: int = 3) -> Counter[str]:
    """Bag of character n-grams of ``text``; n ≥ 2 grams see boundary markers ^ and $."""
    norm = normalize_text(text)
    counts: Counter[str] = Counter()
    if not norm:
        return counts
    for n in range(n_min, n_max + 1):
        padded = norm if n == 1 else f"^{norm}$"
        counts.update(padded[k : k + n] for k in range(len(padded) - n + 1))
    return counts


def text_similarity(a: str, b: str, params: MatchingParams = MatchingParams()) -> float:
    """s_text of seed Appendix B.1: cosine of the n-gram count vectors of ``a`` and ``b``."""
    ca = ngram_counts(a, params.ngram_min, params.ngram_max)
    cb = ngram_counts(b, params.ngram_min, params.ngram_max)
    if not ca or not cb:
        return 0.0
    dot = sum(v * cb[g] for g, v in ca.items())
    norm = math.sqrt(sum(v * v for v in ca.values()) * sum(v * v for v in cb.values()))
    return float(dot / norm)


# ---------------------------------------------------------------------------------------
# Spatial term: where the observed plate is, seen from the prior pose (step 2)


@dataclass(frozen=True, slots=True)
class ObservedPlate:
    """A plate located from one image and the prior pose (map frame)."""

    center_m: FloatArray  # (3,) plate centre
    facing_yaw_rad: float  # yaw of the direction the printed side faces (θ_pc of B.1)
    range_m: float  # camera to plate centre


def observed_plate_in_map(
    corners_px: FloatArray, K: FloatArray, T_world_cam: FloatArray, plate_height_m: float
) -> ObservedPlate | None:
    """Locate a plate of height ``plate_height_m`` from its corners (TL, TR, BR, BL as read).

    Each vertical edge is vertical in the world and ``plate_height_m`` long, so its top and
    bottom corners, on rays d_t and d_b, sit at a·d_t and b·d_b with a·d_t − b·d_b =
    H · up_cam (3 equations, 2 depths, least squares). The centre is the mean of the four
    corners; the facing is right × up with right running from the left edge to the right
    edge. Needs no plate width and no PnP. ``None`` when a depth comes out non-positive
    (corners that no plate in front of the camera can produce).
    """
    R_wc = T_world_cam[:3, :3]
    up_cam = R_wc.T @ _WORLD_UP
    homogeneous = np.column_stack([corners_px, np.ones(4)])
    rays = np.linalg.solve(K, homogeneous.T).T  # (4, 3) rays K⁻¹ [u, v, 1] at depth z = 1
    points = np.empty((4, 3))
    for top, bottom in ((0, 3), (1, 2)):
        A = np.column_stack([rays[top], -rays[bottom]])
        (a, b), *_ = np.linalg.lstsq(A, plate_height_m * up_cam, rcond=None)
        if not (a > 0.0 and b > 0.0):
            return None
        points[top], points[bottom] = a * rays[top], b * rays[bottom]
    center_cam = points.mean(axis=0)
    right_cam = 0.5 * (points[1] + points[2] - points[0] - points[3])
    facing_cam = np.cross(right_cam, up_cam)
    facing_world = R_wc @ facing_cam
    if not np.all(np.isfinite(facing_world)) or math.hypot(*facing_world[:2]) < 1e-12:
        return None
    return ObservedPlate(
        center_m=R_wc @ center_cam + T_world_cam[:3, 3],
        facing_yaw_rad=math.atan2(facing_world[1], facing_world[0]),
        range_m=float(np.linalg.norm(center_cam)),
    )


# ---------------------------------------------------------------------------------------
# The matcher


@dataclass(frozen=True, slots=True)
class CandidateScore:
    """One plausible landmark's terms of seed Appendix B.1."""

    landmark_id: int
    text_similarity: float  # s_text [-]
    spatial_distance_m: float  # d_space [m] (position + κ · heading disagreement)
    score: float  # α s_text + (1 − α) exp(−d_space² / (2 σ_d²)) [-]


@dataclass(frozen=True, slots=True)
class MatchResult:
    """The outcome of matching one observation: a landmark id, or why there is none.

    ``reason`` is "" when matched, else one of: "truncated" (plate cut by the border),
    "no_dictionary_text" (the dictionary rejected the read), "empty_text",
    "no_plausible_landmark" (nothing of the map can be in view from the prior),
    "weak" (best score < min_score), "text_mismatch" (best s_text < min_text_similarity),
    "ambiguous" (best − second < min_margin). ``candidates`` are the plausible landmarks,
    best first.
    """

    landmark_id: int | None
    score: float
    margin: float  # best − second best (1.0 with a single candidate)
    reason: str
    candidates: tuple[CandidateScore, ...] = ()

    @property
    def matched(self) -> bool:
        return self.landmark_id is not None


class LandmarkMatcher:
    """Joint likelihood matching against one prior map and one calibrated camera.

    Precomputes the landmarks' text embeddings and geometry once; :meth:`match` is then a
    few vectorized numpy operations per observation.
    """

    def __init__(
        self, prior_map: PriorMap, camera: CameraInfo, params: MatchingParams = MatchingParams()
    ) -> None:
        self.prior_map = prior_map
        self.camera = camera
        self.params = params
        self._landmarks: tuple[Landmark, ...] = prior_map.landmarks
        self._ids = np.array([lm.id for lm in self._landmarks], dtype=int)
        self._positions = prior_map.positions_m()
        self._normals = (
            np.stack([lm.normal for lm in self._landmarks]) if self._landmarks else np.zeros((0, 3))
        )
        self._normal_yaws = np.array([lm.normal_yaw_rad for lm in self._landmarks])
        self._heights = np.array([lm.height_m for lm in self._landmarks])
        # Label embeddings: vocabulary of every map n-gram, rows L2-normalized.
        labels = sorted({lm.label for lm in self._landmarks})
        self._label_index = {label: k for k, label in enumerate(labels)}
        label_counts = [ngram_counts(label, params.ngram_min, params.ngram_max) for label in labels]
        self._vocabulary = {g: j for j, g in enumerate(sorted(set().union(*label_counts)))}
        matrix = np.zeros((len(labels), len(self._vocabulary)))
        for row, counts in enumerate(label_counts):
            for gram, count in counts.items():
                matrix[row, self._vocabulary[gram]] = count
        norms = np.linalg.norm(matrix, axis=1, keepdims=True)
        self._label_embeddings = matrix / np.where(norms > 0.0, norms, 1.0)
        self._landmark_label_rows = np.array(
            [self._label_index[lm.label] for lm in self._landmarks], dtype=int
        )

    def text_similarities(self, text: str) -> FloatArray:
        """s_text of ``text`` against every landmark, in map order (seed B.1, step 1)."""
        counts = ngram_counts(text, self.params.ngram_min, self.params.ngram_max)
        embedding = np.zeros(len(self._vocabulary))
        for gram, count in counts.items():
            j = self._vocabulary.get(gram)
            if j is not None:
                embedding[j] = count
        # Grams no label has still count in the observation's norm: they lower the cosine.
        norm = math.sqrt(sum(v * v for v in counts.values()))
        if norm == 0.0:
            return np.zeros(len(self._landmarks))
        per_label = self._label_embeddings @ embedding / norm
        return per_label[self._landmark_label_rows]

    def plausible(self, prior: PlanarPose) -> np.ndarray:
        """Boolean mask (map order): landmarks the camera at ``prior`` could be seeing."""
        p = self.params
        if not self._landmarks:
            return np.zeros(0, dtype=bool)
        T_world_cam = camera_pose_in_map(prior, self.camera)
        R_wc, c_w = T_world_cam[:3, :3], T_world_cam[:3, 3]
        in_cam = (self._positions - c_w) @ R_wc  # rows: R_wc^T (p - c)
        depth = in_cam[:, 2]
        distance = np.linalg.norm(in_cam, axis=1)
        # The camera must be on the printed side: (c - p_i) · n_i > 0.
        front = np.einsum("ij,ij->i", c_w - self._positions, self._normals) > 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (in_cam @ np.asarray(self.camera.K, dtype=float).T)[:, :2] / depth[:, None]
        w, h = self.camera.width_px, self.camera.height_px
        mu, mv = p.image_margin_fraction * w, p.image_margin_fraction * h
        in_image = (
            (uv[:, 0] >= -mu) & (uv[:, 0] <= w - 1 + mu)
            & (uv[:, 1] >= -mv) & (uv[:, 1] <= h - 1 + mv)
        )
        return (
            (depth > p.min_range_m) & (distance <= p.max_range_m) & front & in_image
        )

    def score_candidates(
        self, corners_px: FloatArray, text: str, prior: PlanarPose
    ) -> tuple[CandidateScore, ...]:
        """Joint scores of every plausible landmark, best first (seed B.1, steps 1-3)."""
        p = self.params
        mask = self.plausible(prior)
        if not mask.any():
            return ()
        s_text = self.text_similarities(text)
        T_world_cam = camera_pose_in_map(prior, self.camera)
        K = np.asarray(self.camera.K, dtype=float)
        corners = np.asarray(corners_px, dtype=float)
        observed: dict[float, ObservedPlate | None] = {}
        out: list[CandidateScore] = []
        for i in np.flatnonzero(mask):
            height = float(self._heights[i])
            if height not in observed:
                observed[height] = observed_plate_in_map(corners, K, T_world_cam, height)
            obs = observed[height]
            if obs is None:
                continue
            # d_space = ‖(x_pc, y_pc) − (x_i, y_i)‖ + κ · angle_diff(θ_pc, θ_{n_i})   (B.1, 2)
            d_space = math.hypot(*(obs.center_m[:2] - self._positions[i, :2])) + (
                p.kappa_m_per_rad * abs(wrap_angle(obs.facing_yaw_rad - self._normal_yaws[i]))
            )
            # α s_text + (1 − α) exp(−d_space² / (2 σ_d²))                           (B.1, 3)
            score = p.alpha * float(s_text[i]) + (1.0 - p.alpha) * math.exp(
                -(d_space**2) / (2.0 * p.sigma_d_m**2)
            )
            out.append(CandidateScore(int(self._ids[i]), float(s_text[i]), d_space, score))
        out.sort(key=lambda c: (-c.score, c.landmark_id))
        return tuple(out)

    def match(self, observation: SignObservation, prior: PlanarPose) -> MatchResult:
        """m* = argmax_i of the joint score, or a rejection with its reason (seed B.1).

        The candidates are every landmark plausible from ``prior``, not only the
        observation's ``landmark_ids``: a read that the dictionary turned into a
        look-alike text (S1-06 for S1-05) can still find the plate in view.
        """
        p = self.params
        if observation.truncated:
            return MatchResult(None, 0.0, 0.0, "truncated")
        text = observation.text
        if not text:
            if p.require_dictionary_text:
                return MatchResult(None, 0.0, 0.0, "no_dictionary_text")
            text = observation.text_raw
        if not normalize_text(text):
            return MatchResult(None, 0.0, 0.0, "empty_text")
        candidates = self.score_candidates(observation.corners_px, text, prior)
        return decide(candidates, p)


def decide(candidates: tuple[CandidateScore, ...], params: MatchingParams) -> MatchResult:
    """Accept the best candidate only if strong, text-alike and unambiguous."""
    if not candidates:
        return MatchResult(None, 0.0, 0.0, "no_plausible_landmark")
    best = candidates[0]
    margin = best.score - candidates[1].score if len(candidates) > 1 else 1.0
    if best.score < params.min_score:
        reason = "weak"
    elif best.text_similarity < params.min_text_similarity:
        reason = "text_mismatch"
    elif margin < params.min_margin:
        reason = "ambiguous"
    else:
        return MatchResult(best.landmark_id, best.score, margin, "", candidates)
    return MatchResult(None, best.score, margin, reason, candidates)
