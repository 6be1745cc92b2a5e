"""Sign plate detection: four sub-pixel corners per plate, fast, with non-plates rejected.

Sign plates in a roadway are flat rectangles of one strong colour (mileage yellow,
location blue, refuge green) or white, printed with a border line and text, on a grey
wall. The seed's detector is a DBNet (section 2.3.1); PnP needs the plate's four
corners, not a text box, so this one is classic OpenCV:

1. **Input check**: an (H, W, 3) uint8 RGB frame, not black, not saturated, not noise;
   otherwise a clear status and no detection.
2. **Candidates** on a half-resolution copy (4x fewer pixels; the 2x2 averaging halves
   sensor noise): pixels of strong colour (chroma and saturation), split into windows
   of hue so that a cable or pipe of another colour across a plate does not merge with
   it; and pixels of low chroma much brighter than their background (white plates),
   outside the coloured plates. A frame with no candidate pixels ends here: the cheap
   path of frames without a plate.
3. **Shape filter** per region: size, elongation (plates are at least ~2.7:1 on the
   wall; rock-bolt plates and lamp spots are square or ragged), solidity, then a
   quadrilateral (rough corners from a polygon simplification, each side a line fitted
   to the region's boundary). Two halves of a plate cut by a thin occluder are joined;
   a pipe of the plate's colour down the wall across or beside it, which makes the
   region a cross or an L, is cut off (:func:`_without_crossing_bar`).
   Of regions that are one object (a plate in two hue windows, a plate merged with
   bright wall) the biggest, weighed by how well it fills its quad, goes on. White
   regions must hold text (dark strokes spread along them), coloured ones text of any
   colour (:func:`_has_marks`: a blank cabinet or door of a plate's colour and shape
   has none).
4. **Edge refinement** at full resolution, twice (the second pass from the first's
   result, so that the profiles cross each edge square on): colour profiles across
   each edge, two edge estimates per profile (:func:`_colour_crossings`: where the
   colour turns from the wall's to the plate's, never fooled by mortar lines or
   shadows; :func:`_rise_crossings`: where the colour leaves the wall's, precise at a
   thin rim of background blended with the border line), a robust line fit per estimate,
   and the rise line where it is the colour line's rim (:func:`_choose_edge_line`).
   Corners are where adjacent lines meet.
5. **Validation**: each edge supported by enough of its profiles (dirt, a cable, text
   touching the border line take the rest) and straight; the text check again on the
   refined quad. A region that passed the shape and text checks but whose edges were
   not found (dirt, a cable along an edge, a faint rim) is still a plate to read: it is
   reported with its rough corners and ``precise=False`` (a white one only if it holds a
   row of character-sized strokes, :func:`_has_characters`: white wall patches and lamp
   spots fail refinement as often as white plates), below every refined detection, and
   never feeds PnP. Of overlapping detections the best scored, but a whole plate wins over
   a part of it. Plates touching the image border are reported ``truncated`` with
   unrefined corners: they never feed PnP either.
6. **Corners from the printed border line** (:func:`border_refine`), last, on the kept
   detections (a move over 0.12 × the plate height is refused): the line is printed
   on the front face at a fixed inset and width (``DetectorParams.border_inset``,
   ``border_width``, the proportions of ``minesim/signs/texture.py``), so it is free of
   what biases the silhouette: a plate's edge face (its 2 cm thickness, in the plate's
   colour) beside the front face when seen obliquely, and blur. Across each half of each
   edge, the median colour profile is fitted with a model (wall, plate, the line, plate,
   blurred; colours solved in closed form, positions by a grid search, vectorized over
   the eight half-edges); the top and bottom edges go to the line's centre less the
   texture's offset (a fixed fraction of the local plate height). Left and right, that
   offset is foreshortened by the view, which the image alone does not tell, but the far
   side shows no edge face: its silhouette-to-line inset, carried over by the plate's
   perspective (the homography onto the rectangle between the two border lines), places
   the near (taller) side. An edge whose line is not found with good support (faint,
   explaining too little of the profile, out of its range) keeps the silhouette's.
   Each detection states its corner σ for PnP's covariance and gates
   (``DetectorParams.border_corner_sigma_px`` when all four edges sit on the line, else
   ``silhouette_corner_sigma_px``): on the held-out set the largest corner error per
   plate is 0.9 px median with all four on the line and 3.3 px otherwise
   (``tools/analyze_detection.py``).

A :class:`DetectionTrace` passed to :meth:`PlateDetector.detect` records the stage that
dropped each region (``tools/analyze_detection.py`` tabulates the misses by stage).

Known limits (measured by ``tools/eval_perception.py`` and ``tools/analyze_detection.py``
on 1200 generated frames, plates facing 45° towards the vehicle): within 12 m recall is
0.925 and precision 0.979 (F1 0.951); 41 of the 753 plates found are rough detections, and
12 of the 16 false positives are (wedges of wall, a pipe, a blank box). The misses left
are mostly detections off the plate (IoU < 0.5: two plates of one colour side by side
taken as one, a part of a plate), masks that never form (dark, dusty), and white plates
merged with bright wall. With the border line, the signed
corner error of the matches is -0.1 to 0.0 px median per corner and edge over all
bearings (silhouette alone: +0.1 to +0.3 px), but the near vertical edge is still
+0.2 to +0.4 px out at 35-50° and +1.4 to +1.9 px at 50-65° (silhouette alone: +1.2 and
+2.7), where the line is found less often. On the plates the border step sees (12 px and
taller, after suppression) it places about 90 % of the top and bottom edges and about
two thirds of the vertical pairs (tools/analyze_detection.py, --no-border to compare).
Where it is not found the silhouette's corners stay, with their limits: (a)
the near edge face on oblique views; (b) where the background rim outside the border
line is about a pixel wide and the line is dark against a dark wall (yellow and white
plates) or light against a dim one (blue, green), an edge may lie on the border line, up
to rim + line (0.09 × the plate height) inside the plate, and the border model does not
recover it (it searches near the silhouette); (c) a plate partly hidden (a cable, a
prop) can be detected as its visible part. The border model assumes the texture's
proportions: a plate printed otherwise gets corners off by the difference. Far (12-25
m) small detections are less clean (precision 0.61-0.90 there). Latency is over the 8 ms
the issue asks: about 10.5 ms of CPU mean per frame for detection + rectification (p95
about 26 ms; frames with no plate 2.1 ms mean but up to 9.3 ms, where a white non-plate
passes the ink check on its rough quad and is refined before it fails), of which the
silhouette's edge refinement (two passes, each ~1.4 ms a candidate, Python/numpy overhead
more than pixels; the second pass moves corners by 1.1 px median, so it stays) is about
3.3 ms, the candidate search about 2.4 ms and the border step about 1.9 ms (2.1 ms a
plate); the rest is the colour masks and the text checks (tools/eval_perception.py
reports the mean per frame; these figures are from a fast day of the shared machine, and
the same code measured 13-16.5 ms on a slower one: ``tools/bench_detector.py`` compares
two revisions side by side). A white region with next to no ink after the first pass is now dropped
before the second. Compiling the numerical kernels with numba was tried: 20-29 % less
mean time, no change for frames without a plate (OpenCV calls), 26 s of compilation on a
cold cache; not taken.

Pixel convention: OpenCV's (the centre of the top-left pixel is (0, 0)). Corners come out
top-left, top-right, bottom-right, bottom-left as read (upright plates; camera roll up
to about ±40° keeps the order).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.special import expit

from localizer.perception.types import FrameStatus, PlateDetection
from localizer.types import FloatArray

UInt8Image = NDArray[np.uint8]


@dataclass(frozen=True, slots=True)
class DetectorParams:
    """Thresholds of the plate detector. Not from the seed (its detector is a DBNet):
    chosen here on rendered roadway frames and checked by ``tools/eval_perception.py``.
    Intensities are 0-255; sizes in full-resolution pixels unless named otherwise."""

    # Input checks
    dark_max_level: int = 12  # a frame whose brightest pixels stay below this is black
    saturated_fraction: float = 0.9  # share of near-white pixels (>= 250) that is "saturated"
    noise_neighbour_diff: float = 40.0  # median |I(x+1) − I(x)| above this: noise, no scene
    max_candidate_fraction: float = 0.35  # candidate pixels above this share: no scene
    # Coloured plates (candidate mask, on the half-resolution copy)
    min_chroma: int = 14  # max(R,G,B) − min(R,G,B) of a coloured plate pixel
    min_saturation: float = 0.42  # chroma / max(R,G,B); wall, fog and lamps stay below ~0.2
    # White plates: low chroma, much brighter than the background
    white_max_saturation: float = 0.3  # chroma / max(R,G,B) of a white plate pixel
    white_contrast: float = 1.45  # min(R,G,B) / background of min(R,G,B)
    white_min_level: int = 40  # darkest min(R,G,B) a white plate pixel may have
    white_window_px: int = 31  # background window (half-resolution pixels)
    white_min_ink: float = 0.04  # share of dark (text, border) pixels inside a white plate
    white_max_ink: float = 0.6
    # Shape
    min_height_px: float = 5.0  # shorter plates are too small to read or to fix on
    min_width_px: float = 12.0
    min_area_px: float = 60.0  # of the silhouette
    min_elongation: float = 1.2  # width / height in the image (2.7:1 plates seen at ~63°)
    max_elongation: float = 14.0
    # silhouette area / convex hull area, and / fitted quad area (and the inverse): the
    # text and a white border line notch a coloured plate's mask deeply, dirt frays it
    min_solidity: float = 0.55
    min_quad_fill: float = 0.6
    white_min_quad_fill: float = 0.6
    border_margin_px: float = 1.5  # corners this close to the image edge: truncated
    # Edge refinement
    profile_step_px: float = 0.5  # sample spacing along a profile across an edge
    # Where the edge is sought around the candidate's edge. A mask often stops at the
    # border line, up to ~9 % of the plate height inside the plate's edge; it can also
    # reach a little beyond it (blur, the plate's edge faces). The second refinement
    # pass, from the first's result, searches only refine_search_px either side.
    outward_search: float = 0.25  # × plate height, outside the candidate's edge ...
    outward_search_min_px: float = 1.5  # ... within these
    outward_search_max_px: float = 12.0
    inward_search: float = 0.15  # × plate height, inside the candidate's edge ...
    inward_search_min_px: float = 2.0  # ... within these
    inward_search_max_px: float = 8.0
    refine_search_px: float = 1.5
    wall_band: float = 0.1  # beyond the search zone, this × plate height of wall ...
    wall_band_min_px: float = 2.0  # ... (its median colour is the wall's), within these
    wall_band_max_px: float = 4.0
    # RGB distance plate vs wall for a profile to count (dark, dusty frames: 10-20)
    min_edge_contrast: float = 10.0
    # share of an edge's profiles on its fitted line (dirt, a cable, text touching the
    # border line take the rest)
    min_edge_support: float = 0.3
    max_edge_rms_px: float = 1.2  # RMS distance of those edge points to the line
    max_corner_shift: float = 0.5  # refinement may move a corner this × plate height
    max_detections: int = 8  # per frame, best scores first
    # The printed border line (minesim/signs/texture.py: BORDER_INSET_FRACTION,
    # BORDER_WIDTH_FRACTION; the texture rounds both to whole texels)
    border_inset: float = 0.04  # × plate height, from the plate's edge to the line
    border_width: float = 0.05  # × plate height, the line's width
    use_border: bool = True  # place the corners from the border line where it is found
    # [px] 1-σ corner error reported with each detection (feeds PnP's covariance and
    # gates). The largest corner error per matched plate on the held-out set
    # (tools/analyze_detection.py) is 0.9 px median with all four edges on the border line
    # and 3.3 px with some edge from the silhouette (an edge face, blur). Conservative on
    # purpose: claiming 0.5 px made the CAN trust fixes too much (short route, ours' MaxAE
    # 1.17 m at 0.5 / 1.5 px, 0.39 m at 1 / 2 px); here
    border_corner_sigma_px: float = 1.0
    silhouette_corner_sigma_px: float = 2.0

    def __post_init__(self) -> None:
        fractions = {
            "saturated_fraction": self.saturated_fraction,
            "max_candidate_fraction": self.max_candidate_fraction,
            "min_saturation": self.min_saturation,
            "white_max_saturation": self.white_max_saturation,
            "white_min_ink": self.white_min_ink,
            "white_max_ink": self.white_max_ink,
            "min_solidity": self.min_solidity,
            "min_quad_fill": self.min_quad_fill,
            "white_min_quad_fill": self.white_min_quad_fill,
            "min_edge_support": self.min_edge_support,
            "outward_search": self.outward_search,
            "inward_search": self.inward_search,
            "wall_band": self.wall_band,
        }
        for name, value in fractions.items():
            if not 0.0 < value <= 1.0:
                raise ValueError(f"DetectorParams.{name} must be in (0, 1], got {value}")
        if not (self.border_inset > 0.0 and self.border_width > 0.0
                and self.border_inset + self.border_width <= 0.2):
            raise ValueError(
                f"DetectorParams border_inset {self.border_inset} and border_width "
                f"{self.border_width} must be positive and together at most 0.2 (x height)"
            )
        if self.white_min_ink >= self.white_max_ink:
            raise ValueError("DetectorParams.white_min_ink must be below white_max_ink")
        if not 1.0 <= self.min_elongation < self.max_elongation:
            raise ValueError(
                f"DetectorParams elongation range [{self.min_elongation}, "
                f"{self.max_elongation}] is empty or starts below 1"
            )
        if self.white_window_px < 3 or self.white_window_px % 2 == 0:
            raise ValueError(f"white_window_px must be odd and >= 3, got {self.white_window_px}")
        positive = {
            "min_height_px": self.min_height_px,
            "min_width_px": self.min_width_px,
            "min_area_px": self.min_area_px,
            "profile_step_px": self.profile_step_px,
            "outward_search_min_px": self.outward_search_min_px,
            "inward_search_min_px": self.inward_search_min_px,
            "refine_search_px": self.refine_search_px,
            "wall_band_min_px": self.wall_band_min_px,
            "min_edge_contrast": self.min_edge_contrast,
            "max_edge_rms_px": self.max_edge_rms_px,
            "max_corner_shift": self.max_corner_shift,
            "white_contrast": self.white_contrast,
            "noise_neighbour_diff": self.noise_neighbour_diff,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"DetectorParams.{name} must be positive, got {value}")
        if self.profile_step_px > 1.0:
            raise ValueError(f"profile_step_px must be at most 1 px, got {self.profile_step_px}")
        if self.inward_search_max_px < self.inward_search_min_px:
            raise ValueError("inward_search_max_px must be >= inward_search_min_px")
        if self.outward_search_max_px < self.outward_search_min_px:
            raise ValueError("outward_search_max_px must be >= outward_search_min_px")
        if self.wall_band_max_px < self.wall_band_min_px:
            raise ValueError("wall_band_max_px must be >= wall_band_min_px")
        if not (self.border_corner_sigma_px > 0 and self.silhouette_corner_sigma_px > 0):
            raise ValueError("corner sigmas must be > 0")
        if self.max_detections < 1:
            raise ValueError(f"max_detections must be >= 1, got {self.max_detections}")


@dataclass(frozen=True, slots=True)
class DetectionResult:
    """Plates found in one frame, best first, and why there are (not) any."""

    status: FrameStatus
    detections: tuple[PlateDetection, ...] = ()
    detail: str = ""


@dataclass(frozen=True, slots=True)
class EdgeFit:
    """Result of :func:`refine_quad`."""

    corners_px: FloatArray  # (4, 2) TL, TR, BR, BL
    support: float  # least share, over the four edges, of profiles on the fitted line
    rms_px: float  # largest RMS distance of an edge's points to its line
    contrast: float  # median colour distance plate vs wall at the edges


@dataclass(slots=True)
class DetectionTrace:
    """What the detector did with each region of one frame: a debugging aid (pass one
    to :meth:`PlateDetector.detect`; none is kept otherwise, and it costs nothing).

    ``events`` are (stage, quad, detail): ``quad`` (4, 2) full-resolution pixels (a
    region's bounding box before it has corners), ``stage`` the step that dropped it
    (``"size"``, ``"elongation"``, ``"ink_box"``, ``"solidity"``, ``"rough_quad"``,
    ``"quad_fill"``, ``"loose_shape"``, ``"same_object"``, ``"truncated_small"``,
    ``"ink"``, ``"refine1"``, ``"shape1"``, ``"refine2"``, ``"shape2"``,
    ``"corner_shift"``, ``"ink_refined"``, ``"no_text"``, ``"suppressed"``) or ``"candidate"`` /
    ``"detected"`` / ``"truncated"``. ``masks`` holds the half-resolution candidate
    masks (``"coloured"``, ``"white"``)."""

    events: list[tuple[str, FloatArray, str]] = field(default_factory=list)
    masks: dict[str, UInt8Image] = field(default_factory=dict)

    def add(self, stage: str, quad: FloatArray, detail: str = "") -> None:
        self.events.append((stage, np.asarray(quad, dtype=np.float64).reshape(4, 2), detail))


def _box_quad(box: tuple[int, int, int, int]) -> FloatArray:
    """A half-resolution bounding box as a full-resolution quad (TL, TR, BR, BL)."""
    x, y, w, h = box
    return np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]], float) * 2.0


@dataclass(frozen=True, slots=True)
class _Candidate:
    quad_px: FloatArray  # rough corners, full resolution
    truncated: bool
    plate_rgb: FloatArray | None  # the region's median colour (the plate background)
    white: bool
    fill: float = 1.0  # region area / rough quad area (or the inverse)


def check_frame(image: object, expected_size: tuple[int, int] | None = None) -> str:
    """Why ``image`` cannot be read as an RGB frame ("" when it can).

    ``expected_size`` is (width, height) [px], the calibrated camera's: the corners of a
    frame of another size would not match the intrinsics K.
    """
    if not isinstance(image, np.ndarray):
        return f"frame must be a numpy array, got {type(image).__name__}"
    if image.dtype != np.uint8:
        return f"frame must be uint8, got dtype {image.dtype}"
    if image.ndim != 3 or image.shape[2] != 3:
        return f"frame must have shape (H, W, 3), got {image.shape}"
    height, width = image.shape[:2]
    if height < 16 or width < 16:
        return f"frame is too small: {width}x{height} px"
    if expected_size is not None and (width, height) != tuple(expected_size):
        return (
            f"frame is {width}x{height} px but the camera is calibrated for "
            f"{expected_size[0]}x{expected_size[1]} px"
        )
    return ""


class PlateDetector:
    """Finds sign plates in RGB frames (see the module docstring). Stateless per frame."""

    def __init__(self, params: DetectorParams | None = None) -> None:
        self.params = params or DetectorParams()
        # The first refinement pass only has to get close; the second is judged.
        self._first_pass = replace(
            self.params,
            min_edge_support=_FIRST_PASS_SUPPORT * self.params.min_edge_support,
            max_edge_rms_px=_FIRST_PASS_RMS * self.params.max_edge_rms_px,
        )

    def detect(
        self,
        image: UInt8Image,
        expected_size: tuple[int, int] | None = None,
        trace: DetectionTrace | None = None,
    ) -> DetectionResult:
        """Plates in ``image`` ((H, W, 3) uint8 RGB), best first, with a status.
        ``trace`` (optional) collects what each stage did (:class:`DetectionTrace`)."""
        problem = check_frame(image, expected_size)
        if problem:
            return DetectionResult("bad_input", detail=problem)
        p = self.params
        rgb = np.ascontiguousarray(image)
        small = cv2.resize(
            rgb, (rgb.shape[1] // 2, rgb.shape[0] // 2), interpolation=cv2.INTER_AREA
        )
        unusable = self._unusable(small)
        if unusable:
            return DetectionResult("unusable", detail=unusable)

        r, g, b = cv2.split(small)
        high = cv2.max(cv2.max(r, g), b)
        low = cv2.min(cv2.min(r, g), b)
        chroma = cv2.subtract(high, low)
        coloured_raw = _coloured_pixels(chroma, high, p)
        white_raw = _white_pixels(chroma, high, low, p)
        share = (cv2.countNonZero(coloured_raw) + cv2.countNonZero(white_raw)) / low.size
        if share > p.max_candidate_fraction:
            return DetectionResult(
                "unusable",
                detail=f"{100 * share:.0f}% of the frame looks like plate: noise or a colour cast",
            )
        if trace is not None:
            trace.masks["coloured"] = coloured_raw
            trace.masks["white"] = white_raw
        candidates: list[_Candidate] = []
        if cv2.countNonZero(coloured_raw) >= _MIN_MASK_PX:
            hue = cv2.cvtColor(small, cv2.COLOR_RGB2HSV)[..., 0]
            # One mask per window of hues, so that a cable or pipe of another colour
            # crossing a plate does not merge with it into a shape that is no plate.
            for raw in _hue_windows(coloured_raw, hue):
                mask = cv2.morphologyEx(raw, cv2.MORPH_CLOSE, _KERNEL_3)
                candidates.extend(_candidates(mask, raw, small, low, False, p, trace))
        if cv2.countNonZero(white_raw) >= _MIN_MASK_PX:
            # White inside a coloured plate is its text or border line, not a plate.
            if candidates:
                inside = np.zeros_like(white_raw)
                for c in candidates:
                    hull = ((c.quad_px - 0.5) / 2.0).round().astype(np.int32)
                    cv2.fillConvexPoly(inside, hull, 255)
                white_raw = cv2.bitwise_and(
                    white_raw, cv2.bitwise_not(cv2.dilate(inside, _KERNEL_5)))
            # A white plate's text and border line cut its white into a frame and
            # slivers: close over them (5 px), then open to cut thin bridges to bright wall.
            white = cv2.morphologyEx(cv2.morphologyEx(white_raw, cv2.MORPH_CLOSE, _KERNEL_5),
                                     cv2.MORPH_OPEN, _KERNEL_3)
            candidates.extend(_candidates(white, white_raw, small, low, True, p, trace))

        found: list[PlateDetection] = []
        for candidate in _distinct(candidates, trace):
            det = self._verify(rgb, candidate, trace)
            if det is not None:
                found.append(det)
        if not found:
            return DetectionResult("no_plate", detail="no plate-shaped region")
        kept = _suppress_overlaps(found)[: p.max_detections]
        if trace is not None:
            for det in found:
                kept_it = any(det is k for k in kept)
                stage = ("truncated" if det.truncated else "detected") if kept_it else "suppressed"
                trace.add(stage, det.corners_px, f"score {det.score:.2f}")
        kept = [self._place_by_border(rgb, det) for det in kept]
        return DetectionResult("ok", tuple(kept))

    def _place_by_border(self, rgb: UInt8Image, det: PlateDetection) -> PlateDetection:
        """``det`` with its corners placed from the border line (:func:`border_refine`),
        last, on a plate already accepted and kept: the line moves corners by a fraction
        of a pixel to a few (an edge face); a bigger change is something else, and the
        silhouette's corners stay. Sets the corner σ the detection reports: the border
        line's where all four edges were placed from it, else the silhouette's."""
        if det.truncated or not det.precise:
            return det
        corners = det.corners_px
        p = self.params
        silhouette = replace(det, corner_sigma_px=p.silhouette_corner_sigma_px)
        if not p.use_border:
            return silhouette
        placed, on_border = border_refine(rgb, corners, p)
        move = float(np.max(np.linalg.norm(placed - corners, axis=1)))
        if move > _BORDER_MAX_MOVE * _quad_height(corners) or (
                quad_iou(placed, corners) < _BORDER_MIN_IOU):
            return silhouette
        # a corner is as good as the worse of its two edges: only all four on the line
        # make the quad a border-line one
        sigma = p.border_corner_sigma_px if all(on_border) else p.silhouette_corner_sigma_px
        return PlateDetection(placed, score=det.score, corner_sigma_px=sigma)

    def _unusable(self, small: UInt8Image) -> str:
        p = self.params
        grey = cv2.cvtColor(small, cv2.COLOR_RGB2GRAY)
        sparse = grey[::4, ::4]
        _, brightest, _, _ = cv2.minMaxLoc(sparse)
        if brightest < p.dark_max_level:
            return f"frame is black (brightest level {brightest:.0f})"
        near_white = cv2.countNonZero(cv2.compare(sparse, 250, cv2.CMP_GE)) / sparse.size
        if near_white >= p.saturated_fraction:
            return f"frame is saturated ({100 * near_white:.0f}% of pixels at full scale)"
        rows = grey[::8]
        neighbour = float(cv2.absdiff(rows[:, 1:], rows[:, :-1]).mean())
        if neighbour > p.noise_neighbour_diff:
            return f"frame is noise (mean neighbour difference {neighbour:.0f} levels)"
        return ""

    def _verify(
        self, rgb: UInt8Image, candidate: _Candidate, trace: DetectionTrace | None = None
    ) -> PlateDetection | None:
        p = self.params
        quad = candidate.quad_px

        def drop(stage: str, at: FloatArray = quad, detail: str = "") -> None:
            if trace is not None:
                trace.add(stage, at, detail)

        drop("candidate", quad, "white" if candidate.white else "coloured")
        # A region touching the border of the half-resolution mask (blur, wall of the
        # plate's colour beside it) whose quad stays clear of the image border is a whole
        # plate near the edge: refine it (the refined corners are checked again below).
        if candidate.truncated and _touches_border(quad, rgb.shape[1], rgb.shape[0],
                                                   p.border_margin_px):
            # Only part of the plate is in view: no edges to refine, but it must still
            # look like a plate (big enough; a white one carries ink).
            clipped = _clip_quad(quad, rgb.shape[1], rgb.shape[0])
            area = abs(cv2.contourArea(clipped.astype(np.float32)))
            if area < _TRUNCATED_AREA_FACTOR * p.min_area_px:
                return drop("truncated_small")
            if candidate.white and not _has_ink(rgb, clipped, p):
                return drop("ink")
            return PlateDetection(quad, score=0.5, truncated=True)
        if candidate.white and not _has_ink(rgb, quad, p):
            return drop("ink")  # cheap, and most bright wall and bolt plates end here
        if not candidate.white and not _has_marks(rgb, quad):
            return drop("no_text")  # cheap too: coloured wall, boxes, a lit cable
        def rough(stage: str, at: FloatArray = quad, detail: str = "") -> PlateDetection | None:
            # The region passed the shape and text checks, so it is a plate, but its edges
            # were not found: report it for reading, with its rough corners (no PnP).
            if candidate.white and not _has_characters(rgb, quad):
                # white wall patches, lamp spots and pipes fail refinement as often as
                # white plates do: only a row of character-sized strokes tells them apart
                return drop(stage, at, detail)
            drop(stage, at, f"{detail} kept rough".lstrip())
            return PlateDetection(quad, score=_ROUGH_SCORE, precise=False)

        fit = refine_quad(rgb, quad, candidate.plate_rgb, self._first_pass)
        if fit is None:
            return rough("refine1")
        if not _plausible_quad(fit.corners_px, p):
            return rough("shape1", fit.corners_px)
        first = fit.corners_px
        # A white region whose refined quad is clearly not a text plate (next to no ink,
        # or ink in a narrow part of its width: dark clutter beside a bright patch of
        # wall that passed on the rough quad) is cheaper to drop here than after another
        # refinement. Only clearly: a first pass's corners can still cut a plate's text
        # (the full checks wait for the second pass's corners).
        if candidate.white:
            share, spread = _ink_stats(rgb, first)
            if share < _EARLY_INK_SHARE * p.white_min_ink or spread < _EARLY_INK_SPREAD:
                return drop("ink_refined", first, "early")
        # Once more from the refined quad, searching close to it: now the profiles cross
        # each edge square on, which a rough quad (a small plate's short sides) does not
        # guarantee.
        fit = refine_quad(rgb, first, candidate.plate_rgb, p,
                          (p.refine_search_px, p.refine_search_px))
        if fit is None:
            return rough("refine2", first)
        if not _plausible_quad(fit.corners_px, p):
            return rough("shape2", fit.corners_px)
        corners = fit.corners_px
        height = _quad_height(corners)
        shift = float(np.max(np.linalg.norm(corners - quad, axis=1)))
        if shift > p.max_corner_shift * max(height, 4.0):
            return rough("corner_shift", corners, f"{shift:.1f} px")
        if _touches_border(corners, rgb.shape[1], rgb.shape[0], p.border_margin_px):
            return PlateDetection(quad, score=0.5, truncated=True)
        if candidate.white and not _has_ink(rgb, corners, p):
            return drop("ink_refined", corners)
        if not candidate.white and not _has_marks(rgb, corners):
            return drop("no_text", corners)  # a coloured box, a cabinet door: no text on it
        score = (
            fit.support
            * math.exp(-fit.rms_px / p.max_edge_rms_px)
            * min(1.0, fit.contrast / (3.0 * p.min_edge_contrast))
        )
        return PlateDetection(corners, score=float(np.clip(score, 0.0, 1.0)))


_CHAR_PATCH_H = 24  # [px] height of the rectified inside that :func:`_has_characters` reads
_MIN_CHARACTERS = 3  # sign codes have 4-10 characters; blur merges a few
_ROUGH_SCORE = 0.1  # score of a plate whose edges were not refined (below refined ones)
_KERNEL_3 = np.ones((3, 3), np.uint8)
_RESEGMENT_MIN_SHARE = 0.5  # a white region's Otsu outline keeps at least this of its area
_BAR_HEIGHT_RATIO = 1.8  # a column this × the region's typical height: a bar across it
_BAR_MIN_PLATE_PX = 8  # typical column height (half resolution) for a bar to be cut off
_MIN_MASK_PX = 12  # fewer candidate pixels (half resolution): nothing to look at
_HUE_WINDOW = 20  # hue window [OpenCV units, 2°]: 40°
_HUE_STEP = 10  # windows start every 20°
_SAME_OBJECT_IOU = 0.6
_PART_INSIDE = 0.9  # a detection this much inside a bigger one is a part of it ...
_PART_SCORE_RATIO = 0.4  # ... when the bigger one scores at least this × as well
_RECT_ELONGATION_SLACK = 0.85  # a trapezoid's bounding box is less elongated than it
_BRIDGE_OVERLAP = 0.6  # halves of a plate cut by an occluder share this much of their rows
_BRIDGE_HEIGHT_RATIO = 0.35  # ... and differ in height by at most this share
_INK_H, _INK_W = 12, 48  # a white candidate's inside, rectified, to look for text
_INK_MIN_SPREAD = 0.5  # text spans at least this share of the plate's width
_EARLY_INK_SHARE = 0.25  # after the first refinement, a white region with under
_EARLY_INK_SPREAD = 0.25  # this × white_min_ink of ink or this spread is no plate
_KERNEL_5 = np.ones((5, 5), np.uint8)
_MARK_H, _MARK_W = 16, 64  # a coloured candidate's inside, rectified, to look for text
_MARK_MIN_DN = 12.0  # text: its 90th percentile colour difference over the plain 25th
_TRUNCATED_AREA_FACTOR = 3.0  # a truncated plate's visible part: this × min_area_px
_ON_SHARE = 0.35  # rise method: on the plate where this × contrast off the wall ...
_TOP_SHARE = 0.35  # ... a rise topping out below this × contrast is not the plate's edge
_CLIMB_EPS = 0.03  # ... the climb stops where the profile grows by less (× contrast)
_STAY = 0.08  # ... after the top the profile stays off the wall for this × plate height
_STAY_MIN_PX = 2.5
_STAY_MAX_PX = 5.0
_STAY_SHARE = 0.15  # ... ("off the wall": this × contrast, and min_edge_contrast / 2)
_ATTEMPTS = 4  # ... rises tried per profile, outside in
_WALL_LIKE_SHARE = 0.25  # a sample nearer the wall's colour than this × contrast is wall
_RIM_MAX = 0.15  # the rim (strip + border line) is at most this × plate height wide
_RIM_WALL_SHARE = 0.25  # a rim holding more wall-like samples than this is not a rim
_PLATE_SIDE_SHARE = 0.3  # past the edge, the profile gets this × contrast onto the plate side

_CLIMB = 0.12  # ... within this × plate height (within _CLIMB_MIN_PX, _CLIMB_MAX_PX)
_CLIMB_MIN_PX = 2.0
_CLIMB_MAX_PX = 5.0
_FIRST_PASS_SUPPORT = 0.7  # the first refinement pass is accepted with this × support ...
_FIRST_PASS_RMS = 2.0  # ... and this × RMS of the thresholds
_PROFILE_SPACING_PX = 1.5  # between profiles along an edge (fewer on long edges)
_MIN_PROFILES = 8
_MAX_PROFILES = 24
_SPLIT_MIN_SHARE = 0.3  # a side of a split edge fit must hold this share of the points,
_SPLIT_MAX = 0.15  # lie within this × plate height of the whole fit,
_SPLIT_MAX_DEG = 5.0  # and run parallel to it within this
_AGREE_PX = 0.75  # colour and rise lines this close agree
_SCATTER_RATIO = 2.0  # a fit this much more scattered than the other is not trusted
_TRANSITION_PX = 1.0  # a rise's transition from wall to plate spans about this
_INLIER_FLOOR_PX = 0.75  # edge points this close to their line are always inliers


def _hue_windows(coloured: UInt8Image, hue: UInt8Image) -> list[UInt8Image]:
    """``coloured`` split by hue: overlapping windows of :data:`_HUE_WINDOW` OpenCV hue
    units (2° each) every :data:`_HUE_STEP`, those holding enough pixels. An object
    whose hue differs from another's by more than a window lies alone in one of them."""
    hue = np.ascontiguousarray(hue)  # once: OpenCV would copy a channel view per call
    values = hue[coloured > 0]
    quanta = 180 // _HUE_STEP
    counts = np.bincount(values // _HUE_STEP, minlength=quanta)[:quanta]
    span = _HUE_WINDOW // _HUE_STEP
    # Windows holding enough pixels, fullest first; one whose occupied hues another
    # chosen window already holds adds nothing (a single plate's hue lies in two).
    options = []
    counts = counts.tolist()
    for k in range(quanta):
        members = [(k + i) % quanta for i in range(span)]
        total = sum(counts[m] for m in members)
        if total >= _MIN_MASK_PX:
            options.append((total, k, frozenset(m for m in members if counts[m] > 0)))
    chosen: list[tuple[int, frozenset[int]]] = []
    for _, k, occupied in sorted(options, reverse=True):
        if not any(occupied <= other for _, other in chosen):
            chosen.append((k, occupied))
    windows = []
    for k, _ in chosen:
        lo_hue, hi_hue = k * _HUE_STEP, k * _HUE_STEP + _HUE_WINDOW
        band = cv2.inRange(hue, lo_hue, min(hi_hue, 180) - 1)
        if hi_hue > 180:  # the window wraps around red
            band = cv2.bitwise_or(band, cv2.inRange(hue, 0, hi_hue - 180 - 1))
        windows.append(cv2.bitwise_and(coloured, band))
    return windows


def _distinct(candidates: list[_Candidate], trace: DetectionTrace | None = None
              ) -> list[_Candidate]:
    """One candidate per object: of candidates that overlap much (the same plate in two
    hue windows; a plate and the plate merged with bright wall beside it), the biggest,
    weighed by how well it fills its quad."""
    ranked = sorted(candidates,
                    key=lambda c: abs(cv2.contourArea(c.quad_px.astype(np.float32)))
                    * c.fill**2,
                    reverse=True)
    kept: list[_Candidate] = []
    for c in ranked:
        if all(quad_iou(c.quad_px, k.quad_px) < _SAME_OBJECT_IOU for k in kept):
            kept.append(c)
        elif trace is not None:
            trace.add("same_object", c.quad_px)
    return kept


def _coloured_pixels(chroma: UInt8Image, high: UInt8Image, p: DetectorParams) -> UInt8Image:
    strong = cv2.compare(chroma, p.min_chroma, cv2.CMP_GE)
    # chroma >= s * max, saturation without a division
    saturated = cv2.compare(chroma, cv2.convertScaleAbs(high, alpha=p.min_saturation),
                            cv2.CMP_GE)
    return cv2.bitwise_and(strong, saturated)


def _white_pixels(
    chroma: UInt8Image, high: UInt8Image, low: UInt8Image, p: DetectorParams
) -> UInt8Image:
    grey = cv2.compare(chroma, cv2.convertScaleAbs(high, alpha=p.white_max_saturation),
                       cv2.CMP_LE)
    background = _background(low, p.white_window_px)
    bright = cv2.compare(low, cv2.convertScaleAbs(background, alpha=p.white_contrast),
                         cv2.CMP_GE)
    lit = cv2.compare(low, p.white_min_level, cv2.CMP_GE)
    return cv2.bitwise_and(cv2.bitwise_and(grey, bright), lit)


def _background(level: UInt8Image, window_px: int) -> UInt8Image:
    """Local background brightness: a morphological opening on a 1/4-scale copy (small
    bright things — plates, lamps, bolts — removed, so that they do not raise their own
    background), a box blur over ``window_px``, back at full scale."""
    height, width = level.shape
    small = cv2.resize(level, (max(1, width // 4), max(1, height // 4)),
                       interpolation=cv2.INTER_AREA)
    opened = cv2.morphologyEx(small, cv2.MORPH_OPEN, _KERNEL_5)
    window = max(3, window_px // 4) | 1
    smooth = cv2.blur(opened, (window, window))
    return cv2.resize(smooth, (width, height), interpolation=cv2.INTER_LINEAR)


def _candidates(
    mask: UInt8Image,
    raw: UInt8Image,
    small: UInt8Image,
    low: UInt8Image,
    white: bool,
    p: DetectorParams,
    trace: DetectionTrace | None = None,
) -> list[_Candidate]:
    """Plate-shaped regions of a half-resolution mask, as full-resolution candidates.

    ``low`` is min(R, G, B) of ``small``: white regions are segmented again around
    themselves with Otsu's threshold on it (a fixed contrast to the background frays at
    a plate's edge when the wall beside it is bright)."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    height, width = mask.shape
    out: list[_Candidate] = []
    min_area_small = p.min_area_px / 4.0
    contours = list(contours) + _bridged(contours, min_area_small / 2.0)
    for contour in contours:
        if len(contour) < 8:
            continue
        area = cv2.contourArea(contour)
        if area < min_area_small:
            continue
        x, y, w, h = cv2.boundingRect(contour)

        def drop(stage: str, detail: str = "", box: tuple[int, int, int, int] = (x, y, w, h)
                 ) -> None:
            if trace is not None:
                trace.add(stage, _box_quad(box), detail)

        if w * 2 < p.min_width_px or h * 2 < p.min_height_px * 0.8:
            drop("size")
            continue
        if not _elongated_enough(contour, p):
            drop("elongation")
            continue
        if white:
            if not _ink_in_box(low, (x, y, w, h), p):
                drop("ink_box")
                continue  # a bright patch of wall, a lamp, a bolt plate: no text in it
            contour = _resegment(low, contour, (x, y, w, h))
            area = cv2.contourArea(contour)
            x, y, w, h = cv2.boundingRect(contour)
        hull = cv2.convexHull(contour)
        hull_area = cv2.contourArea(hull)
        if hull_area > 0 and area / hull_area < p.min_solidity and not white:
            # A pipe or cable of the plate's colour across it or beside it: cut it off
            cut = _without_crossing_bar(contour, (x, y, w, h))
            if cut is not None:
                contour = cut
                area = cv2.contourArea(contour)
                x, y, w, h = cv2.boundingRect(contour)
                hull = cv2.convexHull(contour)
                hull_area = cv2.contourArea(hull)
        if hull_area <= 0 or area / hull_area < p.min_solidity:
            drop("solidity", f"{area / max(hull_area, 1e-9):.2f}")
            continue
        truncated = x <= 0 or y <= 0 or x + w >= width or y + h >= height
        quad = _rough_quad(hull)
        if quad is None:
            drop("rough_quad")
            continue
        quad_area = abs(cv2.contourArea(quad.astype(np.float32)))
        fill = min(area / quad_area, quad_area / area) if quad_area > 0 else 0.0
        if fill < (p.white_min_quad_fill if white else p.min_quad_fill) and not truncated:
            drop("quad_fill", f"{fill:.2f}")
            continue
        # Half-resolution pixel centre i sits at full-resolution 2i + 0.5; a contour runs
        # through boundary pixel centres, half a (small) pixel inside the region's edge.
        if not truncated and not _plausible_quad(_grow(quad * 2.0 + 0.5, 1.0), p, loose=True):
            drop("loose_shape")
            continue
        quad_full = _grow(_fit_sides(quad, contour) * 2.0 + 0.5, 1.0)
        # The region's own colour (the plate background): a median, robust to the odd
        # text or border pixel the mask caught.
        pixels = small[y:y + h, x:x + w][raw[y:y + h, x:x + w] > 0]
        plate_rgb = _median_rows(pixels) if len(pixels) >= 4 else None
        out.append(_Candidate(quad_full, truncated, plate_rgb, white, fill))
    return out


def _median_rows(values: NDArray[np.uint8]) -> FloatArray:
    """np.median(values, axis=0) of an (n, channels) array, from one partition."""
    n = len(values)
    mid = n // 2
    if n % 2:
        return np.partition(values, mid, axis=0)[mid].astype(np.float64)
    pair = np.partition(values, (mid - 1, mid), axis=0)
    return (pair[mid - 1].astype(np.float64) + pair[mid]) / 2.0


def _bridged(contours: list[NDArray[np.int32]] | tuple, min_area: float
             ) -> list[NDArray[np.int32]]:
    """Regions that are the two halves of one plate cut by a thin occluder (a cable, a
    pipe): pairs side by side with overlapping rows, alike in height, a gap narrower
    than their height; each pair as one convex outline."""
    pieces = []
    for contour in contours:
        if cv2.contourArea(contour) >= min_area:
            pieces.append((cv2.boundingRect(contour), contour))
    pieces.sort(key=lambda item: item[0][0])
    out = []
    for i, ((xa, ya, wa, ha), ca) in enumerate(pieces):
        for (xb, yb, _, hb), cb in pieces[i + 1:]:
            gap = xb - (xa + wa)
            if gap > max(ha, hb):
                break  # sorted by x: the rest are farther still
            overlap = min(ya + ha, yb + hb) - max(ya, yb)
            if (gap < 0 or overlap < _BRIDGE_OVERLAP * min(ha, hb)
                    or abs(ha - hb) > _BRIDGE_HEIGHT_RATIO * max(ha, hb)):
                continue
            out.append(cv2.convexHull(np.concatenate([ca, cb])))
    return out


def _ink_in_box(level: UInt8Image, box: tuple[int, int, int, int], p: DetectorParams) -> bool:
    """Whether a bounding box (half resolution) holds dark strokes spread across it: a
    quick test of a white candidate before any fitting (see :func:`_has_ink`)."""
    x, y, w, h = box
    patch = level[y:y + h, x:x + w]
    if patch.size < 8:
        return False
    paper = _upper_decile(patch)
    ink = patch < 0.55 * paper
    share = float(np.count_nonzero(ink)) / ink.size
    if share < 0.5 * p.white_min_ink:
        return False
    columns = np.flatnonzero(ink.any(axis=0))
    return len(columns) > 0 and (columns[-1] - columns[0] + 1) >= _INK_MIN_SPREAD * w * 0.8


def _upper_decile(values: NDArray[np.uint8]) -> float:
    """The 90th percentile of uint8 values (a histogram: faster than a sort)."""
    hist = cv2.calcHist([np.ascontiguousarray(values)], [0], None, [256], [0, 256]).ravel()
    return float(np.searchsorted(np.cumsum(hist), 0.9 * values.size))


def _resegment(
    level: UInt8Image, contour: NDArray[np.int32], box: tuple[int, int, int, int]
) -> NDArray[np.int32]:
    """The outline of the bright region around ``contour``, thresholded by Otsu's method
    in a window around its bounding ``box``; ``contour`` itself when that fails."""
    x, y, w, h = box
    margin = max(3, h)
    x0, y0 = max(0, x - margin), max(0, y - margin)
    x1, y1 = min(level.shape[1], x + w + margin), min(level.shape[0], y + h + margin)
    window = level[y0:y1, x0:x1]
    _, bright = cv2.threshold(window, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    bright = cv2.morphologyEx(bright, cv2.MORPH_OPEN, _KERNEL_3)
    outlines, _ = cv2.findContours(bright, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                   offset=(x0, y0))
    centre = contour.reshape(-1, 2).mean(axis=0)
    best, best_area = None, 0.0
    for outline in outlines:
        if cv2.pointPolygonTest(outline, (float(centre[0]), float(centre[1])), False) < 0:
            continue
        area = cv2.contourArea(outline)
        if area > best_area:
            best, best_area = outline, area
    # The region must stay the same object: not swallow its surroundings, nor shrink to
    # a piece of it (text strokes cut a white plate's inside into pieces once the thin
    # margins above and below the text are opened away).
    area = max(cv2.contourArea(contour), 1.0)
    if best is None or not _RESEGMENT_MIN_SHARE * area <= best_area <= 2.5 * area:
        return contour
    return best


def _without_crossing_bar(
    contour: NDArray[np.int32], box: tuple[int, int, int, int]
) -> NDArray[np.int32] | None:
    """The region less an upright bar of its colour that runs across or beside it (a
    pipe, a cable down the wall): the columns much taller than the region's typical
    column keep only the rows between the plate's top and bottom lines, fitted on the
    other columns (a bar past the plate's end goes whole). None when there is no such bar,
    the region is short (plates under 16 px) or too little plate is left to fit."""
    x, y, w, h = box
    if h <= _BAR_HEIGHT_RATIO * _BAR_MIN_PLATE_PX:
        return None  # no column can be a bar over a plate tall enough
    region = np.zeros((h, w), np.uint8)
    cv2.drawContours(region, [contour], -1, 1, cv2.FILLED, offset=(-x, -y))
    heights = region.sum(axis=0, dtype=np.int32)
    occupied = heights > 0
    typical = float(np.median(heights[occupied]))
    if typical < _BAR_MIN_PLATE_PX:
        return None  # a pipe as wide as the plate is tall: the cut leaves wedges of pipe
    bar = heights > _BAR_HEIGHT_RATIO * typical
    plate = occupied & ~bar
    columns = np.flatnonzero(plate)
    if not bar.any() or len(columns) < 0.5 * np.count_nonzero(occupied):
        return None
    top = region[:, columns].argmax(axis=0)
    bottom = h - 1 - region[::-1, columns].argmax(axis=0)
    top_line = np.polyfit(columns, top, 1)
    bottom_line = np.polyfit(columns, bottom, 1)
    for c in np.flatnonzero(bar):
        if columns[0] < c < columns[-1]:  # across the plate: keep the plate's rows
            lo = max(0, math.floor(np.polyval(top_line, c)))
            hi = math.ceil(np.polyval(bottom_line, c))
            region[:lo, c] = 0
            region[hi + 1:, c] = 0
        else:  # beside it
            region[:, c] = 0
    outlines, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                   offset=(x, y))
    if not outlines:
        return None
    return max(outlines, key=cv2.contourArea)


def _elongated_enough(contour: NDArray[np.int32], p: DetectorParams) -> bool:
    """A cheap shape check before any fitting: the rotated bounding box's elongation
    (lower than a trapezoid's own, hence the slack). Regions cut by the image border
    pass: their visible part can be any shape."""
    (_, _), (side_a, side_b), _ = cv2.minAreaRect(contour)
    long_side, short_side = max(side_a, side_b), max(min(side_a, side_b), 1e-6)
    return long_side / short_side >= _RECT_ELONGATION_SLACK * p.min_elongation


def _rough_quad(hull: NDArray[np.int32]) -> FloatArray | None:
    """Four rough corners (TL, TR, BR, BL) of a convex hull: a polygon simplification,
    or, failing that, the hull's extreme points along the diagonals."""
    points = hull.reshape(-1, 2).astype(np.float64)
    if len(points) < 4:
        return None
    rough = None
    perimeter = cv2.arcLength(hull, True)
    for eps in (0.02, 0.035, 0.05, 0.08):
        approx = cv2.approxPolyDP(hull, eps * perimeter, True).reshape(-1, 2)
        if len(approx) == 4:
            rough = order_corners(approx.astype(np.float64))
            break
        if len(approx) < 4:
            break
    if rough is None:
        s = points.sum(axis=1)
        d = points[:, 0] - points[:, 1]
        rough = np.stack([points[np.argmin(s)], points[np.argmax(d)], points[np.argmax(s)],
                          points[np.argmin(d)]])
        if len({tuple(q) for q in rough}) < 4:
            return None
        rough = order_corners(rough)
    return rough


def _fit_sides(rough: FloatArray, contour: NDArray[np.int32]) -> FloatArray:
    """Corners where lines fitted to the boundary along each side of ``rough`` meet (the
    vertices of a simplified polygon cut corners and sit on single boundary pixels)."""
    boundary = contour.reshape(-1, 2).astype(np.float64)
    edges = rough[_NEXT_CORNER] - rough  # (4, 2)
    lengths = np.sqrt((edges * edges).sum(axis=1))
    if lengths.min() < 1.0:
        return rough
    directions = edges / lengths[:, None]
    rel_x = boundary[None, :, 0] - rough[:, :1]  # (4, N)
    rel_y = boundary[None, :, 1] - rough[:, 1:]
    along = (rel_x * directions[:, :1] + rel_y * directions[:, 1:]) / lengths[:, None]
    across = rel_x * directions[:, 1:] - rel_y * directions[:, :1]
    near = (np.abs(across) <= 1.5) & (along > 0.15) & (along < 0.85)
    counts = np.count_nonzero(near, axis=1).tolist()
    rough_xy = rough.tolist()
    direction_xy = directions.tolist()
    points = boundary.astype(np.float32)
    lines = []
    for k in range(4):
        if counts[k] < 3:
            lines.append((*rough_xy[k], *direction_xy[k]))
            continue
        vx, vy, x0, y0 = cv2.fitLine(points[near[k]], cv2.DIST_HUBER, 0, 0.01,
                                     0.01).ravel().tolist()
        lines.append((x0, y0, vx, vy))
    corners = []
    for k in range(4):
        corner = _meet(lines[k - 1], lines[k])
        if corner is None or math.hypot(corner[0] - rough_xy[k][0],
                                        corner[1] - rough_xy[k][1]) > 3.0:
            corner = rough_xy[k]  # a fit gone astray (a short, ragged side): keep the rough
        corners.append(corner)
    return np.array(corners)


def order_corners(points: FloatArray) -> FloatArray:
    """Order four image points top-left, top-right, bottom-right, bottom-left.

    Clockwise on screen (image y down) around the centroid, starting at the edge that
    runs most nearly left to right: that is the top edge of an upright plate.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(4, 2)
    xy = pts.tolist()  # four points: plain floats are cheaper than numpy calls
    cx = (xy[0][0] + xy[1][0] + xy[2][0] + xy[3][0]) / 4.0
    cy = (xy[0][1] + xy[1][1] + xy[2][1] + xy[3][1]) / 4.0
    # increasing angle = clockwise on screen (y down)
    order = sorted(range(4), key=lambda i: math.atan2(xy[i][1] - cy, xy[i][0] - cx))
    rightness = []
    for k in range(4):
        (x0, y0), (x1, y1) = xy[order[k]], xy[order[(k + 1) % 4]]
        rightness.append((x1 - x0) / max(math.hypot(x1 - x0, y1 - y0), 1e-12))
    top = rightness.index(max(rightness))
    return pts[order[top:] + order[:top]]


def _grow(quad: FloatArray, by_px: float) -> FloatArray:
    xy = quad.tolist()  # four corners: plain floats are cheaper than numpy calls
    cx = (xy[0][0] + xy[1][0] + xy[2][0] + xy[3][0]) / 4.0
    cy = (xy[0][1] + xy[1][1] + xy[2][1] + xy[3][1]) / 4.0
    out = []
    for x, y in xy:
        norm = max(math.hypot(x - cx, y - cy), 1e-9)
        out.append((x + (x - cx) / norm * by_px, y + (y - cy) / norm * by_px))
    return np.array(out)


def _quad_height(c: FloatArray) -> float:
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = c.tolist()
    return 0.5 * (math.hypot(x3 - x0, y3 - y0) + math.hypot(x2 - x1, y2 - y1))


def _quad_width(c: FloatArray) -> float:
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = c.tolist()
    return 0.5 * (math.hypot(x1 - x0, y1 - y0) + math.hypot(x2 - x3, y2 - y3))


def _plausible_quad(c: FloatArray, p: DetectorParams, loose: bool = False) -> bool:
    """Convex, big enough, plate-like elongation."""
    pts = c.tolist()
    if not all(math.isfinite(v) for xy in pts for v in xy):
        return False
    edges = [(pts[(k + 1) % 4][0] - pts[k][0], pts[(k + 1) % 4][1] - pts[k][1])
             for k in range(4)]
    cross = [edges[k][0] * edges[(k + 1) % 4][1] - edges[k][1] * edges[(k + 1) % 4][0]
             for k in range(4)]
    if not (all(v > 0 for v in cross) or all(v < 0 for v in cross)):
        return False
    height, width = _quad_height(c), _quad_width(c)
    slack = 0.75 if loose else 1.0
    if height < p.min_height_px * slack or width < p.min_width_px * slack:
        return False
    elongation = width / max(height, 1e-9)
    low = p.min_elongation * (0.85 if loose else 1.0)
    return low <= elongation <= p.max_elongation


def _clip_quad(c: FloatArray, width: int, height: int) -> FloatArray:
    return np.column_stack([np.clip(c[:, 0], 0, width - 1), np.clip(c[:, 1], 0, height - 1)])


def _touches_border(c: FloatArray, width: int, height: int, margin: float) -> bool:
    return bool(
        np.any(c[:, 0] < margin)
        or np.any(c[:, 1] < margin)
        or np.any(c[:, 0] > width - 1 - margin)
        or np.any(c[:, 1] > height - 1 - margin)
    )


_NEXT_CORNER = np.array([1, 2, 3, 0])
_EDGE_INDEX = np.arange(4)


@functools.cache
def _profile_ts(n_profiles: int) -> FloatArray:
    """Where an edge's ``n_profiles`` profiles cross it (share of its length), cached."""
    ts = np.linspace(0.12, 0.88, n_profiles)
    ts.setflags(write=False)
    return ts


def _clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to [low, high] (low <= high), as float(np.clip(...))."""
    return float(min(max(value, low), high))


def _squared_norm(v: FloatArray) -> FloatArray:
    """Sum of squares over the last axis (3 colour channels), the channels added one by
    one (as :func:`_colour_distance`)."""
    return v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2]


def _colour_distance(a: FloatArray, b: FloatArray) -> FloatArray:
    """Euclidean distance over the last axis (3 colour channels) of ``a`` − ``b``: the
    channels added one by one (numpy's reduce over a 3-long axis costs 3x as much)."""
    d = a - b
    d *= d
    return np.sqrt(d[..., 0] + d[..., 1] + d[..., 2])


def _max_ahead(values: FloatArray, window: int) -> FloatArray:
    """Per row, the largest of the ``window`` values after each column (the last value
    repeated past the end): a dilation; columns 0 .. n − 2."""
    return cv2.dilate(values, np.ones((1, window), np.uint8), anchor=(0, 0),
                      borderType=cv2.BORDER_REPLICATE)[:, 1:]


def _min_ahead(values: FloatArray, window: int) -> FloatArray:
    """Per row, the least of the ``window`` values after each column (the last value
    repeated past the end): an erosion; columns 0 .. n − 1."""
    low = cv2.erode(values, np.ones((1, window), np.uint8), anchor=(0, 0),
                    borderType=cv2.BORDER_REPLICATE)
    return np.concatenate([low[:, 1:], low[:, -1:]], axis=1)


def refine_quad(
    rgb: UInt8Image,
    quad: FloatArray,
    plate_rgb: FloatArray | None = None,
    params: DetectorParams | None = None,
    search_px: tuple[float, float] | None = None,
) -> EdgeFit | None:
    """Sub-pixel corners of the plate near ``quad`` (TL, TR, BR, BL), by line fits to
    edge points found on colour profiles across each edge (see the module docstring).

    ``plate_rgb`` is the plate's background colour (None: no refinement possible).
    ``search_px`` is how far (outside, inside) of ``quad``'s edges the plate's edges may
    lie; by default the candidate search of ``params``. None when an edge cannot be found.
    """
    p = params or DetectorParams()
    quad = np.asarray(quad, dtype=np.float64)
    height = max(_quad_height(quad), 1.0)
    if search_px is None:
        out_reach = _clamp(p.outward_search * height, p.outward_search_min_px,
                           p.outward_search_max_px)
        inward = _clamp(p.inward_search * height, p.inward_search_min_px,
                        p.inward_search_max_px)
    else:
        out_reach, inward = (float(v) for v in search_px)
    band = _clamp(p.wall_band * height, p.wall_band_min_px, p.wall_band_max_px)
    # Outside → inside: wall band, search zone, room for the rise past the edge.
    climb_px = _clamp(_CLIMB * height, _CLIMB_MIN_PX, _CLIMB_MAX_PX)
    offsets = np.arange(out_reach + band, -inward - climb_px - 1.0 - 1e-9, -p.profile_step_px)
    # All profiles of the four edges in one remap: (profiles, samples, xy).
    edges = quad[_NEXT_CORNER] - quad
    lengths = np.sqrt((edges * edges).sum(axis=1))
    if lengths.min() < 2.0:
        return None
    counts = [int(min(max(length / _PROFILE_SPACING_PX, _MIN_PROFILES), _MAX_PROFILES))
              for length in lengths.tolist()]
    edge_of = np.repeat(_EDGE_INDEX, counts)  # the edge of each profile
    ts = np.concatenate([_profile_ts(n) for n in counts])  # away from the corners
    base = quad[edge_of] + ts[:, None] * edges[edge_of]
    # Clockwise on screen: the outward normal is the direction turned left.
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / lengths[:, None]
    outward = normals[edge_of]
    sample_x = (base[:, :1] + offsets[None, :] * outward[:, :1]).astype(np.float32)
    sample_y = (base[:, 1:] + offsets[None, :] * outward[:, 1:]).astype(np.float32)
    profiles = cv2.remap(rgb, sample_x, sample_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    # The wall's colour per profile: the median beyond the search zone (robust to a
    # mortar line or a bolt there).
    in_band = profiles[:, offsets > out_reach, :]
    middle = in_band.shape[1] // 2
    wall = np.partition(in_band, middle, axis=1)[:, middle : middle + 1, :]
    if plate_rgb is None:
        return None
    plate = np.asarray(plate_rgb, np.float32)
    distance = _colour_distance(profiles, wall)  # (profiles, samples)
    plate_level = _colour_distance(plate, wall[:, 0, :])
    stay_px = _clamp(_STAY * height, _STAY_MIN_PX, _STAY_MAX_PX)
    colour_at, colour_ok, contrast = _colour_crossings(
        profiles, wall, plate, offsets, (out_reach, inward), climb_px, p, distance)
    rise_at, rise_ok, _ = _rise_crossings(
        distance, offsets, (out_reach, inward), climb_px, stay_px, plate_level, p)
    wall_like = distance < (_WALL_LIKE_SHARE * contrast)[:, None]
    # Edge points of every profile at once (an edge's rows share its normal).
    colour_points = base + colour_at[:, None] * outward
    rise_points = base + rise_at[:, None] * outward

    lines, supports, rmses = [], [], []
    start = 0
    rim_px = max(2.0, _RIM_MAX * height)
    for k, n_profiles in enumerate(counts):
        sl = slice(start, start + n_profiles)
        start += n_profiles
        chosen = _choose_edge_line(
            (colour_points[sl], colour_ok[sl], colour_at[sl]),
            (rise_points[sl], rise_ok[sl], rise_at[sl]),
            normals[k].tolist(), offsets, wall_like[sl], rim_px, height, p)
        if chosen is None:
            return None
        x0, y0, vx, vy, rms, n_inliers = chosen
        rmses.append(rms)
        supports.append(n_inliers / n_profiles)
        lines.append((x0, y0, vx, vy))
    if min(supports) < p.min_edge_support or max(rmses) > p.max_edge_rms_px:
        return None
    corners = []
    for k in range(4):
        corner = _meet(lines[k - 1], lines[k])
        if corner is None:
            return None
        corners.append(corner)
    return EdgeFit(np.array(corners), float(min(supports)), float(max(rmses)),
                   _median(contrast))


def _choose_edge_line(
    colour: tuple[FloatArray, NDArray[np.bool_], FloatArray],
    rise: tuple[FloatArray, NDArray[np.bool_], FloatArray],
    normal: list[float],
    offsets: FloatArray,
    wall_like: NDArray[np.bool_],
    rim_px: float,
    height: float,
    p: DetectorParams,
) -> _LineFit | None:
    """One edge's line from its two sets of edge points, each (points, valid, offset
    along the outward ``normal``) per profile.

    The colour crossings (:func:`_colour_crossings`) are the anchor: wall structures never
    pass for the plate there, but a thin rim of background blended with a dark or light
    border line can, so the line may lie up to the rim's width inside the edge. The
    rises (:func:`_rise_crossings`) find the rim's outer side precisely, but a mortar
    line or shadow right beside the plate can fool them. The rise line is taken when it
    is straight, parallel to the colour line, outside it by no more than a rim's width,
    and the band between them is no wall (or the two agree); else the colour line.
    """
    split = max(2.0, _SPLIT_MAX * height)
    max_rms = p.max_edge_rms_px
    fits: list[_LineFit | None] = []
    for points, ok, _ in (colour, rise):
        n_ok = int(np.count_nonzero(ok))
        fits.append(_fit_edge_line(points[ok], normal, max_rms, split)
                    if n_ok >= max(3, p.min_edge_support * len(ok)) else None)
    colour_fit, rise_fit = fits
    colour_good = colour_fit is not None and colour_fit[4] <= max_rms
    rise_good = rise_fit is not None and rise_fit[4] <= max_rms
    if not (colour_good and rise_good):
        if colour_good or rise_good:
            return colour_fit if colour_good else rise_fit
        candidates = [f for f in (colour_fit, rise_fit) if f is not None]
        return min(candidates, key=lambda f: f[4]) if candidates else None  # judged later
    assert colour_fit is not None and rise_fit is not None
    nx, ny = normal
    # > 0: the rise line is outside
    gap = (rise_fit[0] - colour_fit[0]) * nx + (rise_fit[1] - colour_fit[1]) * ny
    parallel = abs(rise_fit[2] * colour_fit[2] + rise_fit[3] * colour_fit[3]) >= _COS_SPLIT_MAX
    # A colour line scattered over both sides of a thin rim has no direction to speak of.
    parallel |= colour_fit[4] > _SCATTER_RATIO * rise_fit[4] + _INLIER_FLOOR_PX / 2
    if parallel and abs(gap) <= _AGREE_PX:
        return rise_fit
    if not (parallel and 0.0 < gap <= rim_px):
        return colour_fit
    # The band between the two lines, on the profiles where both found the edge.
    _, colour_ok, colour_at = colour
    _, rise_ok, rise_at = rise
    both = colour_ok & rise_ok
    # (short of the rise's own transition, which is partly wall by nature)
    band = ((offsets[None, :] > colour_at[both, None])
            & (offsets[None, :] < rise_at[both, None] - _TRANSITION_PX))
    samples = np.count_nonzero(band)
    if samples == 0:
        return rise_fit
    wall_share = np.count_nonzero(band & wall_like[both]) / samples
    return rise_fit if wall_share <= _RIM_WALL_SHARE else colour_fit


_LineFit = tuple[float, float, float, float, float, int]  # x0, y0, vx, vy, RMS, inliers
_COS_SPLIT_MAX = math.cos(math.radians(_SPLIT_MAX_DEG))


def _colour_crossings(
    profiles: FloatArray,
    wall: FloatArray,
    plate_rgb: FloatArray,
    offsets: FloatArray,
    search: tuple[float, float],
    reach_px: float,
    p: DetectorParams,
    to_wall: FloatArray | None = None,
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """Where each profile crosses the plate edge (offset along the outward normal).

    ``profiles``: (n, samples, 3) colours sampled from outside inwards every
    ``profile_step_px``; ``wall``: (n, 1, 3) the wall's colour per profile; ``plate_rgb``:
    the plate's background colour; ``search`` = (outside, inside) extent of the zone the
    edge lies in.

    Each sample is scored ``s = |c − wall| − |c − plate|``: negative where the colour is
    nearer the wall's, positive where nearer the plate's. Mortar lines, bolt plates and
    shadows are not the plate's colour, so they stay negative, however much they differ
    from the wall; a blurred step from wall to plate crosses zero at its centre, an
    aliased one between the last wall pixel and the first plate pixel. The plate's
    colour is taken near each edge (lighting and dirt vary across a plate): the mean of
    the profile's inner samples close to ``plate_rgb``. The edge is the outermost zero
    crossing in the zone after which the profile reaches :data:`_PLATE_SIDE_SHARE` of
    the plate's contrast within ``reach_px``. ``to_wall``: the profiles' colour distance
    to the wall when the caller has it. Returns (offset at the edge, valid, contrast).
    """
    step = p.profile_step_px
    n_profiles, n_samples, _ = profiles.shape
    rows = np.arange(n_profiles)
    out_reach, inward = search
    contrast_global = _colour_distance(plate_rgb[None, :], wall[:, 0, :])
    # The plate's colour near this edge: inner samples close to the plate colour.
    inner = profiles[:, offsets < -inward, :]
    near = _colour_distance(inner, plate_rgb) < 0.5 * contrast_global[:, None]
    weight = near[..., None].astype(np.float32)
    count = weight.sum(axis=1)
    local = np.where(count > 0, (inner * weight).sum(axis=1) / np.maximum(count, 1.0),
                     plate_rgb[None, :])
    if to_wall is None:
        to_wall = _colour_distance(profiles, wall)
    to_plate = _colour_distance(profiles, local[:, None, :])
    score = to_wall - to_plate
    contrast = _colour_distance(local, wall[:, 0, :])
    # Crossings from wall side (< 0) to plate side (>= 0), between samples j and j + 1.
    rising = (score[:, :-1] < 0) & (score[:, 1:] >= 0)
    mid = 0.5 * (offsets[:-1] + offsets[1:])
    rising &= ((mid <= out_reach + step) & (mid >= -inward - step))[None, :]
    # ... after which the profile gets well onto the plate side within reach_px.
    reach = max(1, round(reach_px / step))
    best_ahead = _max_ahead(score, reach)
    rising &= best_ahead >= (_PLATE_SIDE_SHARE * contrast)[:, None]
    j = rising.argmax(axis=1)
    found = rising[rows, j]
    s0, s1 = score[rows, j], score[rows, np.minimum(j + 1, n_samples - 1)]
    frac = np.minimum(np.maximum(-s0 / np.maximum(s1 - s0, 1e-6), 0.0), 1.0)
    at_edge = offsets[j] - frac * step
    valid = found & (contrast >= p.min_edge_contrast)
    return at_edge, valid, contrast


def _rise_crossings(
    distance: FloatArray,
    offsets: FloatArray,
    search: tuple[float, float],
    climb_px: float,
    stay_px: float,
    plate_level: FloatArray | None,
    p: DetectorParams,
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """Where each profile's colour distance to the wall rises at the plate edge.

    ``distance``: (profiles, samples) colour distance to the wall, sampled from outside
    inwards every ``profile_step_px``; ``search`` = (outside, inside) extent of the zone
    the edge lies in; ``plate_level``: the plate background's distance to the wall, per
    profile (None: unknown, the profile's largest distance stands in).

    The plate starts at the outermost sample in the zone that is clearly off the wall
    (:data:`_ON_SHARE` of the plate's contrast, and ``min_edge_contrast``). From there
    the profile climbs to the top of its rise (for at most ``climb_px``: a blurred edge
    rises over pixels); a rise that tops out below :data:`_TOP_SHARE` of the plate's
    contrast is something else (a mortar line, a bolt, a reflection) and the search
    goes on past it; so it does when the profile falls back to the wall colour within
    ``stay_px`` after the top. The edge is where the profile crosses half of that top, or half of
    the plate level when that is lower (a light border line right after a thin strip
    of background colour would otherwise lift the level and pull the edge inwards):
    an aliased step's midpoint between the last wall pixel and the first plate pixel, a
    blurred step's centre. Returns (offset at the edge, valid, rise).
    """
    step = p.profile_step_px
    n_profiles, n_samples = distance.shape
    rows = np.arange(n_profiles)
    index = np.arange(n_samples)
    out_reach, inward = search
    band = offsets > out_reach
    in_band = distance[:, band]
    wall = np.partition(in_band, in_band.shape[1] // 2, axis=1)[:, in_band.shape[1] // 2]
    excess = distance - wall[:, None]
    if plate_level is None:
        contrast = excess[:, ~band].max(axis=1)
    else:
        contrast = np.maximum(plate_level - wall, p.min_edge_contrast)
    on = excess >= np.maximum(p.min_edge_contrast, _ON_SHARE * contrast)[:, None]
    on &= (offsets >= -inward)[None, :]
    first_searched = int(np.argmax(~band))
    start_from = np.full(n_profiles, first_searched)
    done = np.zeros(n_profiles, bool)
    top = np.zeros(n_profiles, int)
    climb = max(1, round(climb_px / step))
    eps = _CLIMB_EPS * contrast
    stay = max(1, round(stay_px / step))
    low_ahead = _min_ahead(excess, stay)
    off_level = np.maximum(0.5 * p.min_edge_contrast, _STAY_SHARE * contrast)[:, None]
    off_level = off_level[:, 0]
    # The top of a climb from sample j: the first sample from j on where the profile
    # no longer grows by eps to the next (the last sample: none left to grow to).
    grows = np.zeros((n_profiles, n_samples), bool)
    grows[:, :-1] = distance[:, 1:] > distance[:, :-1] + eps[:, None]
    climb_stop = np.minimum.accumulate(
        np.where(grows, n_samples - 1, index[None, :])[:, ::-1], axis=1)[:, ::-1]
    # The first sample from j on that is on (next_on) or off (next_off) the plate
    # level; n_samples where there is none (also at j = n_samples).
    next_on = _next_true(on)
    next_off = _next_true(~on)
    top_share = _TOP_SHARE * contrast
    for _ in range(_ATTEMPTS):
        s_idx = next_on[rows, start_from]
        has = (s_idx < n_samples) & ~done
        if not has.any():
            break
        s_idx = np.minimum(s_idx, n_samples - 1)
        # climb from the start while the profile grows, for at most ``climb`` samples
        t_idx = np.minimum(climb_stop[rows, s_idx], s_idx + climb)
        tall = excess[rows, t_idx] >= top_share
        # ... and the profile must not fall back to the wall right after the top: a
        # mortar line or a bolt's rim does, the plate (strip, border line) does not.
        tall &= low_ahead[rows, t_idx] >= off_level
        accept = has & tall
        top = np.where(accept, t_idx, top)
        done |= accept
        # Next try: after this structure, where the profile is back off the plate level.
        start_from = np.where(has & ~tall, next_off[rows, t_idx + 1], start_from)
    rise = np.minimum(excess[rows, top], contrast)
    level = wall + 0.5 * rise
    # The crossing of the level: after the last sample below it, before the top.
    below = (distance < level[:, None]) & (index[None, :] < top[:, None])
    last_below = n_samples - 1 - below[:, ::-1].argmax(axis=1)
    nxt = np.minimum(last_below + 1, n_samples - 1)
    d0, d1 = distance[rows, last_below], distance[rows, nxt]
    frac = np.minimum(np.maximum((level - d0) / np.maximum(d1 - d0, 1e-6), 0.0), 1.0)
    at_edge = offsets[last_below] - frac * step
    valid = (
        done
        & below[rows, last_below]
        & (rise >= p.min_edge_contrast)
        & (at_edge <= out_reach + step)
        & (at_edge >= -inward - step)
    )
    return at_edge, valid, rise


def _next_true(flags: NDArray[np.bool_]) -> NDArray[np.intp]:
    """Per row of ``flags`` (n, m): for each column j in 0 .. m, the first column from j
    on that is True; m where none is."""
    n, m = flags.shape
    out = np.full((n, m + 1), m, dtype=np.intp)
    columns = np.where(flags, np.arange(m), m)
    out[:, :m] = np.minimum.accumulate(columns[:, ::-1], axis=1)[:, ::-1]
    return out


def _fit_edge_line(
    points: FloatArray, outward: list[float], max_rms_px: float, max_split_px: float
) -> _LineFit | None:
    """Robust straight line through an edge's points: (x0, y0, unit direction vx, vy,
    inlier RMS, inliers), or None.

    A Huber fit, then least squares on its inliers (profiles that caught something else
    — a bolt plate, a text stroke, a reflection — are dropped). When the points still
    scatter more than ``max_rms_px``, they may lie on two parallel lines: the plate's
    edge and, just inside it, the inner side of its border line (where a thin rim of
    background was lost). Each side of the first line is then fitted alone, and the
    outer one is kept if it is straight, holds enough of the points, and runs parallel
    to and within ``max_split_px`` of the whole fit.
    """
    fit = _robust_line(points)
    if fit is None or fit[4] <= max_rms_px:
        return fit
    x0, y0, vx, vy = fit[:4]
    nx, ny = outward
    outer = (points[:, 0] - x0) * nx + (points[:, 1] - y0) * ny > 0
    for side in (outer, ~outer):
        if np.count_nonzero(side) < max(3, _SPLIT_MIN_SHARE * len(points)):
            continue
        part = _robust_line(points[side])
        if part is None or part[4] > max_rms_px:
            continue
        parallel = abs(part[2] * vx + part[3] * vy) >= _COS_SPLIT_MAX
        apart = abs((part[0] - x0) * nx + (part[1] - y0) * ny)
        if parallel and apart <= max_split_px:
            return part
    return fit


def _robust_line(points: FloatArray) -> _LineFit | None:
    # An edge has 8-24 points: the residual arithmetic on plain floats costs less than
    # numpy's per-call overhead.
    vx, vy, x0, y0 = cv2.fitLine(points.astype(np.float32), cv2.DIST_HUBER, 0, 0.01,
                                 0.01).ravel().tolist()
    xy = points.tolist()
    residual = [(x - x0) * vy - (y - y0) * vx for x, y in xy]
    magnitude = [abs(r) for r in residual]
    spread = 1.4826 * sorted(magnitude)[len(magnitude) // 2]
    limit = max(_INLIER_FLOOR_PX, 3.0 * spread)
    inliers = [i for i, m in enumerate(magnitude) if m <= limit]
    n_inliers = len(inliers)
    if n_inliers < 3:
        return None
    if n_inliers < len(xy):
        vx, vy, x0, y0 = cv2.fitLine(points[inliers].astype(np.float32), cv2.DIST_L2, 0,
                                     0.01, 0.01).ravel().tolist()
        residual = [(x - x0) * vy - (y - y0) * vx for x, y in (xy[i] for i in inliers)]
    rms = math.sqrt(sum(r * r for r in residual) / len(residual))
    return x0, y0, vx, vy, rms, n_inliers


def _meet(l1: tuple[float, ...], l2: tuple[float, ...]) -> tuple[float, float] | None:
    """Where two lines (x0, y0, vx, vy, ...) meet; None when they are (nearly) parallel."""
    ax, ay, bx, by = l1[2], l1[3], l2[2], l2[3]
    det = -ax * by + ay * bx
    if abs(det) < 1e-6:
        return None
    rx, ry = l2[0] - l1[0], l2[1] - l1[1]
    t = (-rx * by + ry * bx) / det
    return l1[0] + t * ax, l1[1] + t * ay


def _median(values: FloatArray) -> float:
    """The median of a 1-D array (as np.median, without its overhead)."""
    n = len(values)
    if n % 2:
        return float(np.partition(values, n // 2)[n // 2])
    pair = np.partition(values, (n // 2 - 1, n // 2))
    return 0.5 * (float(pair[n // 2 - 1]) + float(pair[n // 2]))


def _has_characters(rgb: UInt8Image, corners: FloatArray) -> bool:
    """Whether a white region holds a row of dark characters: at least
    :data:`_MIN_CHARACTERS` separate strokes of a character's height (a third to nine
    tenths of the inside) and at most its width, their centres on one line. Stricter
    than :func:`_has_ink`, which one dark blob spread wide (a shadow, a cable) passes."""
    c = np.asarray(corners, dtype=np.float64)
    aspect = _quad_width(c) / max(_quad_height(c), 1e-6)
    width = int(np.clip(round(_CHAR_PATCH_H * aspect), _CHAR_PATCH_H, 12 * _CHAR_PATCH_H))
    grey = cv2.cvtColor(_inside_patch(rgb, c, 0.08, width, _CHAR_PATCH_H), cv2.COLOR_RGB2GRAY)
    ink = (grey < 0.55 * _upper_decile(grey)).astype(np.uint8)
    _, _, stats, centroids = cv2.connectedComponentsWithStats(ink, connectivity=8)
    heights, widths = stats[1:, cv2.CC_STAT_HEIGHT], stats[1:, cv2.CC_STAT_WIDTH]
    strokes = ((heights >= 0.33 * _CHAR_PATCH_H) & (heights <= 0.9 * _CHAR_PATCH_H)
               & (widths <= 1.2 * heights))
    if np.count_nonzero(strokes) < _MIN_CHARACTERS:
        return False
    rows = centroids[1:, 1][strokes]
    on_line = np.abs(rows - np.median(rows)) <= 0.15 * _CHAR_PATCH_H
    return bool(np.count_nonzero(on_line) >= _MIN_CHARACTERS)


def _inside_patch(rgb: UInt8Image, corners: FloatArray, shrink: float, width: int,
                  height: int) -> UInt8Image:
    """The inside of the quad ``corners`` (shrunk by ``shrink`` towards its centre, off
    the border line), rectified to ``width`` x ``height``: what the text checks read."""
    inner = _shrink_towards_centre(np.asarray(corners, dtype=np.float64), shrink)
    target = np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]],
                      np.float32)
    warp = cv2.getPerspectiveTransform(inner.astype(np.float32), target)
    return cv2.warpPerspective(rgb, warp, (width, height), flags=cv2.INTER_AREA,
                               borderMode=cv2.BORDER_REPLICATE)


def _has_ink(rgb: UInt8Image, corners: FloatArray, p: DetectorParams) -> bool:
    """A white plate carries dark text: a share of clearly dark pixels inside it, spread
    along its width (a rock-bolt plate's nut is one blob in the middle)."""
    share, spread = _ink_stats(rgb, corners)
    return p.white_min_ink <= share <= p.white_max_ink and spread >= _INK_MIN_SPREAD


def _ink_stats(rgb: UInt8Image, corners: FloatArray) -> tuple[float, float]:
    """Inside the quad ``corners``: the share of clearly dark (ink) pixels, and the share
    of its width between the first and the last column holding ink."""
    grey = cv2.cvtColor(_inside_patch(rgb, corners, 0.1, _INK_W, _INK_H), cv2.COLOR_RGB2GRAY)
    paper = _upper_decile(grey)
    ink = grey < 0.55 * paper
    share = float(np.count_nonzero(ink)) / ink.size
    if share == 0.0:
        return share, 0.0
    columns = np.flatnonzero(ink.any(axis=0))
    return share, (columns[-1] - columns[0] + 1) / _INK_W


def _has_marks(rgb: UInt8Image, corners: FloatArray) -> bool:
    """A coloured plate carries text: across the middle of the plate, a tenth of the
    pixels or more differ from the plate's colour by :data:`_MARK_MIN_DN` more than its
    plain quarter does. A blank coloured box (a cabinet, a door) is plain but for noise
    and shading (measured: at most 9 DN on the eval set's distractors; 14 DN and up on
    plates whose text contrast is 10 DN, dusty and dark)."""
    patch = _inside_patch(rgb, corners, 0.12, _MARK_W, _MARK_H).astype(np.float32)
    middle = patch[_MARK_H // 4: _MARK_H - _MARK_H // 4].reshape(-1, 3)
    n = len(middle)  # even: the median is the mean of the two middle values
    pair = np.partition(middle, (n // 2 - 1, n // 2), axis=0)
    background = 0.5 * (pair[n // 2 - 1] + pair[n // 2])
    distance = _colour_distance(middle, background)
    plain, marked = _percentiles(distance, (25.0, 90.0))
    return bool(marked - plain >= _MARK_MIN_DN)


def _percentiles(values: FloatArray, qs: tuple[float, ...]) -> list[float]:
    """np.percentile's (linear) percentiles of a 1-D array, from one partition."""
    n = len(values)
    at = [q / 100.0 * (n - 1) for q in qs]
    below = [math.floor(a) for a in at]
    kth = sorted({k for b in below for k in (b, min(b + 1, n - 1))})
    part = np.partition(values, kth)
    out = []
    for a, b in zip(at, below, strict=True):
        lo, hi = float(part[b]), float(part[min(b + 1, n - 1)])
        t = a - b
        # numpy's lerp: from the nearer end
        out.append(hi - (hi - lo) * (1.0 - t) if t >= 0.5 else lo + (hi - lo) * t)
    return out


def _shrink_towards_centre(c: FloatArray, fraction: float) -> FloatArray:
    centre = c.mean(axis=0)
    return centre + (c - centre) * (1.0 - fraction)


def quad_iou(a: FloatArray, b: FloatArray) -> float:
    """Intersection over union of two convex quadrilaterals (any vertex order)."""
    inter, area_a, area_b = _convex_overlap(a, b)
    union = area_a + area_b - inter
    return inter / union if union > 0 else 0.0


def _convex_overlap(a: FloatArray, b: FloatArray) -> tuple[float, float, float]:
    """(intersection area, area of a, area of b) of the convex hulls of two point sets.

    OpenCV finds the hulls and tells disjoint pairs apart cheaply, but its
    ``intersectConvexConvex`` can be off by a tenth of the area when two edges are nearly
    collinear, as a plate's silhouette and border-line quads are (held-out frame 000112:
    593 px² for 636, and the border line's corners were refused): overlapping pairs are
    measured again with shapely, exactly."""
    ha = cv2.convexHull(np.asarray(a, np.float32).reshape(-1, 1, 2))
    hb = cv2.convexHull(np.asarray(b, np.float32).reshape(-1, 1, 2))
    inter, _ = cv2.intersectConvexConvex(ha, hb)
    if inter <= 0.0:
        return 0.0, float(cv2.contourArea(ha)), float(cv2.contourArea(hb))
    pa = shapely.convex_hull(shapely.multipoints(np.asarray(a, dtype=np.float64).reshape(-1, 2)))
    pb = shapely.convex_hull(shapely.multipoints(np.asarray(b, dtype=np.float64).reshape(-1, 2)))
    return (float(shapely.area(shapely.intersection(pa, pb))), float(shapely.area(pa)),
            float(shapely.area(pb)))


def _suppress_overlaps(found: list[PlateDetection]) -> list[PlateDetection]:
    """Of detections that overlap, the best scored; but a whole plate wins over a part of
    it (a white plate's text block, a coloured plate's inside), which can fit better."""
    ranked = sorted(found, key=lambda d: (not d.truncated, d.precise, d.score), reverse=True)
    kept: list[PlateDetection] = []
    for det in ranked:
        clash = [i for i, k in enumerate(kept) if quad_iou(det.corners_px, k.corners_px) >= 0.3]
        if not clash:
            kept.append(det)
            continue
        if len(clash) == 1 and not det.truncated:
            other = kept[clash[0]]
            if (det.precise >= other.precise
                    and _inside_share(other.corners_px, det.corners_px) >= _PART_INSIDE
                    and det.score >= _PART_SCORE_RATIO * other.score):
                kept[clash[0]] = det
    return kept


def _inside_share(inner: FloatArray, outer: FloatArray) -> float:
    """Share of the quad ``inner``'s area inside the quad ``outer``."""
    inter, area, _ = _convex_overlap(inner, outer)
    return inter / area if area > 0 else 0.0


def _line_through(a: list[float] | tuple[float, float], b: list[float] | tuple[float, float]
                  ) -> tuple[float, float, float, float]:
    """The line from point ``a`` through ``b``: (x0, y0, unit direction vx, vy)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    norm = max(math.hypot(dx, dy), 1e-12)
    return a[0], a[1], dx / norm, dy / norm


def border_refine(
    rgb: UInt8Image, corners: FloatArray, params: DetectorParams | None = None
) -> tuple[FloatArray, tuple[bool, bool, bool, bool]]:
    """Corners placed from the printed border line (see the module docstring, step 6).

    ``corners`` (TL, TR, BR, BL) are the silhouette's. Returns the new corners and, per
    edge (top, right, bottom, left), whether the border placed it (else the silhouette's
    edge stays)."""
    p = params or DetectorParams()
    c = np.asarray(corners, dtype=np.float64)
    none = (False, False, False, False)
    models = _edge_models(rgb, c, p)
    if models is None:
        return c, none
    fits, outward, heights = models
    centre = p.border_inset + 0.5 * p.border_width  # border centre from the edge / height
    # Lines as (x0, y0, vx, vy) floats: four corners, numpy calls cost more than the math.
    xy = c.tolist()
    new_lines = [_line_through(xy[k], xy[(k + 1) % 4]) for k in range(4)]
    used = [False] * 4

    def shifted(k: int, depth_rel: tuple[float, float]) -> tuple[float, float, float, float]:
        """Edge k's silhouette line moved inwards by ``depth_rel`` × the local height at
        its two ends."""
        (x0, y0), (x1, y1) = xy[k], xy[(k + 1) % 4]
        nx, ny = outward[k]
        d0, d1 = depth_rel[0] * heights[k][0], depth_rel[1] * heights[k][1]
        return _line_through((x0 - d0 * nx, y0 - d0 * ny), (x1 - d1 * nx, y1 - d1 * ny))

    def less(pair: tuple[float, float], value: float) -> tuple[float, float]:
        return pair[0] - value, pair[1] - value

    # Top and bottom: the border centre line lies centre × the plate's height inside.
    for k in (0, 2):
        fit = fits[k]
        if fit is not None:
            new_lines[k] = shifted(k, less(fit[1], centre))
            used[k] = True
    # Left and right: the border's inset in the horizontal direction is foreshortened by
    # the view, which the image alone does not tell (the plate's aspect ratio is not
    # known here); but the far side shows no edge face, so its inset (wall step to
    # border centre), carried over by the plate's perspective (the homography onto the
    # rectangle between the two border lines), places the near side.
    fit_right, fit_left = fits[1], fits[3]
    if fit_right is not None and fit_left is not None:
        top, bottom = new_lines[0], new_lines[2]
        b_right, b_left = shifted(1, fit_right[1]), shifted(3, fit_left[1])
        # The far side's front edge: its silhouette line (the model's wall step is less
        # robust to a mortar line or a shadow beside the plate), less the silhouette's
        # own offset from the front face that the border measured on the top and bottom
        # edges of this plate (blur and rendering put it a fraction of a pixel outside).
        offsets = []
        for k in (0, 2):
            fit = fits[k]
            if fit is not None:
                d0, d1 = less(fit[1], centre)
                offsets.append((d0 * heights[k][0] + d1 * heights[k][1]) / 2.0)
        bias = min(max((offsets[0] + offsets[1]) / 2.0, -_BORDER_MAX_BIAS_PX),
                   _BORDER_MAX_BIAS_PX) if len(offsets) == 2 else 0.0
        e_right = shifted(1, (bias / heights[1][0],) * 2)
        e_left = shifted(3, (bias / heights[3][0],) * 2)
        quad = [_meet(top, b_left), _meet(top, b_right),
                _meet(bottom, b_right), _meet(bottom, b_left)]
        steps = [_meet(top, e_left), _meet(top, e_right),
                 _meet(bottom, e_right), _meet(bottom, e_left)]
        if all(q is not None for q in quad + steps):
            unit = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
            G = cv2.getPerspectiveTransform(np.array(quad, np.float32), unit)
            s = cv2.perspectiveTransform(np.array(steps, np.float64).reshape(-1, 1, 2), G)
            s = s.reshape(4, 2).tolist()
            inset_left = -0.5 * (s[0][0] + s[3][0])
            inset_right = 0.5 * (s[1][0] + s[2][0]) - 1.0
            near = 3 if heights[3][0] >= heights[1][0] else 1  # the taller side is nearer
            far = 4 - near
            inset_far = inset_right if near == 3 else inset_left
            inset_near = inset_left if near == 3 else inset_right
            if 0.0 < inset_far <= inset_near * (1.0 + _BORDER_INSET_SLACK):
                x = -inset_far if near == 3 else 1.0 + inset_far
                ends = np.array([[x, 0.0], [x, 1.0]], np.float64).reshape(-1, 1, 2)
                back = cv2.perspectiveTransform(ends, np.linalg.inv(G)).reshape(2, 2).tolist()
                if near == 3:
                    back = back[::-1]  # the left edge runs bottom to top
                new_lines[near] = _line_through(back[0], back[1])
                new_lines[far] = e_right if far == 1 else e_left
                used[near] = used[far] = True
    out = []
    for k in range(4):
        corner = _meet(new_lines[k - 1], new_lines[k])
        if corner is None:
            return c, none
        out.append(corner)
    return np.array(out), (used[0], used[1], used[2], used[3])



def _edge_models(
    rgb: UInt8Image, c: FloatArray, p: DetectorParams
) -> tuple[list[tuple[tuple[float, float], tuple[float, float]] | None], list[list[float]],
           tuple[tuple[float, float], ...]] | None:
    """Per edge (top, right, bottom, left): the wall step and the border centre, each as
    depths inside the silhouette line at the edge's two ends, in units of the local
    plate height, from models fitted to the median colour profiles of the edge's two
    halves (:func:`_fit_border_models`; two, so that a silhouette line that is off in
    direction is put right too), or None where the border line is not found; with the
    outward normals (4 × (x, y)) and the local plate heights at each edge's two ends."""
    edges = c[_NEXT_CORNER] - c
    lengths = np.sqrt((edges * edges).sum(axis=1))
    if lengths.min() < 4.0:
        return None
    directions = edges / lengths[:, None]
    outward = np.column_stack([directions[:, 1], -directions[:, 0]])
    corner_xy, normal_xy, length = c.tolist(), outward.tolist(), lengths.tolist()

    def across(i: int, k: int) -> float:
        """Distance of corner i from edge k's line."""
        return abs((corner_xy[i][0] - corner_xy[k][0]) * normal_xy[k][0]
                   + (corner_xy[i][1] - corner_xy[k][1]) * normal_xy[k][1])

    # Local plate heights at each edge's ends: across the top and bottom edges (the
    # border's offset grows with them, in perspective), the vertical edges' lengths.
    heights = (
        (across(3, 0), across(2, 0)),  # top, at TL and TR
        (length[1], length[1]),
        (across(1, 2), across(0, 2)),  # bottom, at BR and BL
        (length[3], length[3]),
    )
    if min(min(pair) for pair in heights) < _BORDER_MIN_HEIGHT_PX:
        return None  # the line is a pixel wide or less: the silhouette is as good
    # Two stretches per edge (_BORDER_SPANS: away from the corners, where the other
    # edges' lines run).
    t0, t1 = _BORDER_CENTRES_T
    h_fit = np.array([h0 + (h1 - h0) * t for h0, h1 in heights for t in (t0, t1)])
    # Samples from the wall outside to _BORDER_SEARCH × height inside, as fractions of
    # the local height (so that the line stays at one sample on a perspective edge).
    out_rel = _BORDER_OUT_PX / h_fit + _BORDER_SNAP
    rel = -out_rel[:, None] + (_BORDER_SEARCH + out_rel)[:, None] * _BORDER_FRACTION[None, :]
    # _BORDER_PROFILES profiles per stretch, all eight stretches in one remap
    t_all = _BORDER_T_ALL  # (8, n)
    k_all = _BORDER_K_ALL
    h_ends = np.array(heights)[k_all]  # (8, 2)
    h_loc = h_ends[:, :1] + (h_ends[:, 1:] - h_ends[:, :1]) * t_all  # (8, n)
    base = c[k_all][:, None, :] + t_all[..., None] * edges[k_all][:, None, :]  # (8, n, 2)
    depth = rel[:, None, :] * h_loc[..., None]  # (8, n, samples)
    xy = base[:, :, None, :] - depth[..., None] * outward[k_all][:, None, None, :]
    prof = cv2.remap(rgb, xy[..., 0].reshape(-1, _BORDER_SAMPLES).astype(np.float32),
                     xy[..., 1].reshape(-1, _BORDER_SAMPLES).astype(np.float32),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    # the median profile of each stretch: robust to a cable, dirt or a bolt across it
    half = _BORDER_PROFILES // 2  # even: the mean of the two middle values
    pair = np.partition(prof.reshape(8, _BORDER_PROFILES, _BORDER_SAMPLES, 3),
                        (half - 1, half), axis=1)
    y = (pair[:, half - 1].astype(np.float32) + pair[:, half]) * np.float32(0.5)
    halves = _fit_border_models(y, (rel * h_fit[:, None]).astype(np.float32), h_fit,
                                _BORDER_HORIZONTAL, p)
    fits: list[tuple[tuple[float, float], tuple[float, float]] | None] = []
    for k in range(4):
        first, second = halves[2 * k], halves[2 * k + 1]
        if first is None and second is None:
            fits.append(None)
        elif first is None or second is None:
            e, centre = first if first is not None else second
            fits.append(((e, e), (centre, centre)))  # a parallel shift
        else:
            # the straight line through the two stretches' values, at the edge's ends
            ends = []
            for a, b in zip(first, second, strict=True):
                slope = (b - a) / (t1 - t0)
                ends.append((a - slope * t0, a + slope * (1.0 - t0)))
            fits.append((ends[0], ends[1]))
    return fits, normal_xy, heights


_BORDER_SPANS = ((0.15, 0.5), (0.5, 0.85))  # the two stretches of an edge (share of it)
_BORDER_CENTRES_T = tuple(0.5 * (a + b) for a, b in _BORDER_SPANS)
_BORDER_PROFILES = 12  # profiles per half edge
_BORDER_SAMPLES = 32  # samples per profile across an edge
_BORDER_FRACTION = np.linspace(0.0, 1.0, _BORDER_SAMPLES)
_BORDER_T_ALL = np.tile(np.array([np.linspace(a, b, _BORDER_PROFILES)
                                  for a, b in _BORDER_SPANS]), (4, 1))  # (8, profiles)
_BORDER_K_ALL = np.repeat(np.arange(4), 2)  # the edge of each stretch
_BORDER_HORIZONTAL = np.repeat(np.array([True, False, True, False]), 2)


def _fit_border_models(
    y: FloatArray, x: FloatArray, h: FloatArray, horizontal: NDArray[np.bool_],
    p: DetectorParams,
) -> list[tuple[float, float] | None]:
    """(wall step e, border centre c) / h per stretch of edge, from its median profile
    ``y`` (n, samples, 3) at depths ``x`` (n, samples) [px] inside the silhouette line;
    ``horizontal`` (n,): on the top or bottom edge.

    The model, per edge: the wall's colour until the step e, the plate's, the border
    line (of the texture's width, or narrower where foreshortened) centred at c, the
    plate's again; blurred by a logistic kernel of scale σ (a blur's exact shape matters
    little here, and the logistic is cheap). Its three colours (plate, wall − plate,
    line − plate) enter linearly and are solved for in closed form; (e, c, σ) by least
    squares over a coarse grid and a finer one around its best, with a parabola through
    the last three values of e and of c. The top and bottom edges hold m = c − e to the
    texture's centre offset (± _BORDER_CENTRE_TOL); the left and right ones to
    [_BORDER_MIN_FORESHORTENED, _BORDER_MAX_FORESHORTENED] (the inset foreshortened, or
    widened by an edge face). None where the line explains too little of the profile
    (under half of a plain step's residual), is faint, at the end of its range, or a
    colour comes out beyond what a camera shows."""
    centre = p.border_inset + 0.5 * p.border_width
    width_share = p.border_width / centre
    n_fits = len(h)
    lo = np.where(horizontal, centre - _BORDER_CENTRE_TOL, _BORDER_MIN_FORESHORTENED) * h
    hi = np.where(horizontal, centre + _BORDER_CENTRE_TOL, _BORDER_MAX_FORESHORTENED) * h
    yc = (y - y.mean(axis=1, keepdims=True)).astype(np.float32)
    c_step = _BORDER_C_STEP * h  # (n,)
    n_c = _BORDER_C_COUNT

    def search(e_grid: FloatArray, c_grid: FloatArray, sigmas: FloatArray, e_ref: FloatArray
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
        m = c_grid[:, None, :] - e_grid[:, :, None]  # (n, e, c)
        inside = (m >= lo[:, None, None]) & (m <= hi[:, None, None])
        # the line's half width: foreshortened with m, never wider than the texture's
        half = 0.5 * np.minimum(width_share * (c_grid - e_ref[:, None]),
                                p.border_width * h[:, None])
        sse, amplitude, plain = _border_sse(yc, x, e_grid, c_grid, np.maximum(half, 0.05),
                                            sigmas)
        return np.where(inside[..., None], sse, np.inf), amplitude, plain

    rows = np.arange(n_fits)
    # the wall step: near the silhouette line, or up to the border line's width and
    # inset outside it (a silhouette that stopped at the line's inner side)
    reach = _BORDER_E_REACH_PX + _BORDER_SNAP * h  # (n,)
    n_e = min(int(np.ceil(float(reach.max()) * 2.0 / _BORDER_E_SPACING_PX)) + 1,
              _BORDER_E_COUNT)
    e0 = np.linspace(-reach, np.full(n_fits, _BORDER_E_REACH_PX), n_e, axis=1)  # (n, e)
    first_c = lo - reach
    n_c0 = int(np.ceil(float(((hi + _BORDER_E_REACH_PX - first_c) / c_step).max()))) + 1
    c0 = first_c[:, None] + c_step[:, None] * np.arange(n_c0)[None, :]
    s0 = np.broadcast_to(np.asarray(_BORDER_SIGMAS_PX), (n_fits, len(_BORDER_SIGMAS_PX)))
    sse, _, plain = search(e0, c0, s0, np.zeros(n_fits))
    flat = sse.reshape(n_fits, -1)
    best = np.argmin(flat, axis=1)
    valid = np.isfinite(flat[rows, best])
    ie, ic, isg = np.unravel_index(best, sse.shape[1:])
    e_best = e0[rows, ie]
    # finer, around the coarse optimum
    e1 = e_best[:, None] + _BORDER_E_FINE_PX[None, :]
    c1 = c0[rows, ic][:, None] + (c_step / 3.0)[:, None] * np.arange(-n_c, n_c + 1)[None, :]
    s1 = np.asarray(_BORDER_SIGMAS_PX)[isg][:, None] * np.array(
        [1.0 / _BORDER_SIGMA_FINE, 1.0, _BORDER_SIGMA_FINE])[None, :]
    sse, amplitude, _ = search(e1, c1, s1, e_best)
    flat = sse.reshape(n_fits, -1)
    best = np.argmin(flat, axis=1)
    je, jc, js = np.unravel_index(best, sse.shape[1:])
    least = flat[rows, best]
    e_at, c_at = e1[rows, je], c1[rows, jc]
    # the optimum inside the range of m, not at its end: else the line is elsewhere
    m = c_at - e_at
    explained = least / np.maximum(plain, 1e-9)
    with np.errstate(invalid="ignore"):
        accept = (valid & np.isfinite(least)
                  & ~((m - lo < 0.5 * c_step) | (hi - m < 0.5 * c_step)
                      | (amplitude[rows, je, jc, js]
                         < _BORDER_MIN_CONTRAST_SHARE * p.min_edge_contrast)
                      | (explained > _BORDER_EXPLAINED)))
    e = e_at + np.array(_vertices(sse[rows, :, jc, js], je,
                                  float(_BORDER_E_FINE_PX[1] - _BORDER_E_FINE_PX[0])))
    c = c_at + np.array(_vertices(sse[rows, je, :, js], jc, c_step / 3.0))
    e_rel, c_rel = (e / h).tolist(), (c / h).tolist()
    return [(e_rel[k], c_rel[k]) if ok else None for k, ok in enumerate(accept.tolist())]


def _vertices(values: FloatArray, at: NDArray[np.intp], spacing: FloatArray | float
              ) -> list[float]:
    """Per row of ``values`` (n, m): the sub-grid offset of the minimum of a parabola
    through its values at ``at`` (n,) and the two neighbours, times ``spacing``; 0 at an
    end of the row, beside a non-finite value, or where the parabola opens downwards.
    On floats (a few rows: numpy calls cost more than the arithmetic)."""
    rows = values.tolist()
    spacings = np.broadcast_to(spacing, (len(rows),)).tolist()
    out = []
    for row, i, step in zip(rows, at.tolist(), spacings, strict=True):
        shift = 0.0
        if 0 < i < len(row) - 1:
            a, b, c = row[i - 1], row[i], row[i + 1]
            denom = a - 2.0 * b + c
            if math.isfinite(a) and math.isfinite(b) and math.isfinite(c) and denom > 0:
                shift = min(max(0.5 * (a - c) / denom, -0.5), 0.5) * step
        out.append(shift)
    return out


def _border_sse(
    yc: FloatArray, x: FloatArray, e_grid: FloatArray, c_grid: FloatArray, half: FloatArray,
    sigmas: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Residual sums of squares (n, e, c, σ) of :func:`_fit_border_models`' model for the
    mean-free profiles ``yc`` (n, samples, 3) over the per-edge grids ``e_grid`` (n, ne),
    ``c_grid`` (n, nc) with line half widths ``half`` (n, nc), ``sigmas`` (n, ns) [px];
    the line's colour contrast there; and per edge the least residual of a plain
    blurred step (no line). The step and the line are computed apart and combined in
    the 2 x 2 normal equations (the mean is taken out), so the cost grows with ne + nc,
    not ne × nc."""
    f32 = np.float32
    n_fits = len(yc)
    xs = x[:, None, None, :].astype(f32)
    S = sigmas[:, None, :, None].astype(f32)
    step = expit((e_grid[:, :, None, None].astype(f32) - xs) / S)  # (n, e, σ, samples)
    # The line: expit((x − c + h) / σ) − expit((x − c − h) / σ), from one exponential
    # (expit(u ± h') = 1 / (1 + exp(−u) exp(∓h')); an overflow to inf gives 0, as it should)
    u = (xs - c_grid[:, :, None, None].astype(f32)) / S  # (n, c, σ, samples)
    h_s = half[:, :, None, None].astype(f32) / S
    with np.errstate(over="ignore"):
        decay = np.exp(-u)
        # in place: 1 / (1 + decay e^−h') − 1 / (1 + decay e^h')
        box = decay * np.exp(-h_s)
        box += 1.0
        np.reciprocal(box, out=box)
        decay *= np.exp(h_s)
        decay += 1.0
        box -= np.reciprocal(decay, out=decay)
    step -= step.mean(axis=-1, keepdims=True)
    box -= box.mean(axis=-1, keepdims=True)
    n_e, n_c, n_s, n = step.shape[1], box.shape[1], step.shape[2], step.shape[3]
    s11 = (step * step).sum(-1)  # (n, e, σ)
    s22 = (box * box).sum(-1)  # (n, c, σ)
    # (n, σ, e, samples) @ (n, σ, samples, c) -> (n, σ, e, c)
    s12 = np.matmul(step.transpose(0, 2, 1, 3), box.transpose(0, 2, 3, 1))
    b1 = (step.reshape(n_fits, -1, n) @ yc).reshape(n_fits, n_e, n_s, 3)
    b2 = (box.reshape(n_fits, -1, n) @ yc).reshape(n_fits, n_c, n_s, 3)
    # Everything below on (n, σ, e, c): the 2 x 2 solve's colour sums in closed form, with
    # b1·b1, b2·b2, b1·b2 over the channels (no (n, e, c, σ, 3) arrays).
    b11 = _squared_norm(b1).transpose(0, 2, 1)[..., None]  # (n, σ, e, 1)
    b22 = _squared_norm(b2).transpose(0, 2, 1)[:, :, None, :]  # (n, σ, 1, c)
    b12 = np.matmul(b1.transpose(0, 2, 1, 3), b2.transpose(0, 2, 3, 1))  # (n, σ, e, c)
    t11 = s11.transpose(0, 2, 1)[..., None]
    t22 = s22.transpose(0, 2, 1)[:, :, None, :]
    det = np.maximum(t11 * t22 - s12 * s12, 1e-9)
    yy = (yc * yc).sum(axis=(1, 2))
    explained = (t22 * b11 - 2.0 * s12 * b12 + t11 * b22) / det
    sse = yy[:, None, None, None] - explained
    a2_sq = (t11 * t11 * b22 - 2.0 * t11 * s12 * b12 + s12 * s12 * b11) / (det * det)
    # Colours a camera can show: every channel of both differences within the bound (on
    # (n, σ, e, c, 3): a fifth of the grid fails, too many to pick out one by one).
    limit = _BORDER_MAX_AMPLITUDE
    bound = limit * det  # det > 0
    physical = np.ones(det.shape, bool)
    for ch in range(3):
        v1 = np.ascontiguousarray(b1[..., ch].transpose(0, 2, 1))[..., None]  # (n, σ, e, 1)
        v2 = np.ascontiguousarray(b2[..., ch].transpose(0, 2, 1))[:, :, None, :]  # (n, σ, 1, c)
        c12_v2, c12_v1 = s12 * v2, s12 * v1
        physical &= np.abs(t22 * v1 - c12_v2) <= bound
        physical &= np.abs(t11 * v2 - c12_v1) <= bound
    sse = np.where(physical, sse, np.inf).transpose(0, 2, 3, 1)  # (n, e, c, σ)
    amplitude = np.sqrt(np.maximum(a2_sq, 0.0)).transpose(0, 2, 3, 1)
    plain = yy[:, None, None] - _squared_norm(b1) / np.maximum(s11, 1e-9)
    return sse, amplitude, plain.reshape(n_fits, -1).min(axis=1)


_BORDER_MIN_HEIGHT_PX = 12.0  # smaller plates: their border line is under a pixel wide
_BORDER_OUT_PX = 3.0  # profiles start this far outside the silhouette (the wall) ...
_BORDER_SEARCH = 0.2  # ... and reach this × plate height inside it
_BORDER_E_REACH_PX = 0.6  # wall step within this of the silhouette line [px] ...
_BORDER_SNAP = 0.1  # ... or further outside by this × height (a silhouette on the line)
_BORDER_E_SPACING_PX = 0.4  # coarse grid of the wall step: this spacing ...
_BORDER_E_COUNT = 7  # ... or this many steps (big plates)
_BORDER_E_FINE_PX = np.array([-0.2, 0.0, 0.2])  # ... refined about the coarse best
_BORDER_C_STEP = 0.012  # coarse grid of the border centre, × height; fine: a third
_BORDER_C_COUNT = 3  # fine steps either side of the coarse best
_BORDER_SIGMAS_PX = (0.35, 0.6, 1.0)  # blur scale (coarse grid) ...
_BORDER_SIGMA_FINE = 1.3  # ... refined by this factor either way
_BORDER_EXPLAINED = 0.5  # the line must halve the residual of a plain step
_BORDER_MAX_AMPLITUDE = 280.0  # [DN] colour differences a camera can show
_BORDER_MIN_CONTRAST_SHARE = 2.0  # line contrast at least this × min_edge_contrast
_BORDER_CENTRE_TOL = 0.025  # top / bottom: m within this × height of the texture's
_BORDER_MAX_FORESHORTENED = 0.15  # left / right: m at most this × height (edge face) ...
_BORDER_MIN_FORESHORTENED = 0.02  # ... and at least this (seen very obliquely)
_BORDER_INSET_SLACK = 0.15  # near side's inset may fall short of the far one's by this share
_BORDER_MAX_MOVE = 0.12  # the border may move a corner this × plate height at most
_BORDER_MIN_IOU = 0.85  # ... and keep the quad's area this much the same
_BORDER_MAX_BIAS_PX = 0.5  # silhouette offset carried from the top and bottom, at most
