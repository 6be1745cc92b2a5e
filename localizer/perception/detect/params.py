"""The plate detector's parameters: every tuned threshold and size, in one place.

Not from the seed (its detector is a DBNet, section 2.3.1): chosen on rendered roadway
frames and checked by ``tools/eval_perception.py`` and ``tools/analyze_detection.py``.
Intensities are 0-255 (DN); sizes in full-resolution pixels unless named otherwise;
"× plate height" means a fraction of the candidate's (or detection's) mean side length;
"× contrast" a fraction of the plate-to-wall colour distance of the profile at hand.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class DetectorParams:
    """Thresholds and sizes of the plate detector, grouped by the stage that uses them
    (the package docstring describes the stages). Frozen; :meth:`__post_init__` rejects
    values outside a field's meaningful range with a ``ValueError`` naming the field."""

    # --- Input checks (frame.py) ---------------------------------------------------------
    dark_max_level: int = 12  # [DN] a frame whose brightest pixels stay below this is black
    saturated_level: int = 250  # [DN] a pixel this bright is at full scale ...
    saturated_fraction: float = 0.9  # ... and this share of such pixels is "saturated"
    noise_neighbour_diff: float = 40.0  # [DN] mean |I(x+1) − I(x)| above this: noise, no scene
    max_candidate_fraction: float = 0.35  # candidate pixels above this share: no scene
    # The black and saturation tests read every unusable_grid_step-th pixel of every
    # unusable_grid_step-th row, the noise test every noise_row_step-th row (whole rows:
    # neighbouring pixels), of the half-resolution copy
    unusable_grid_step: int = 4
    noise_row_step: int = 8

    # --- Candidate masks (masks.py, mask_proposer.py; on the half-resolution copy) -------
    # Coloured plates: strong chroma and saturation (wall, fog and lamps are near grey)
    min_chroma: int = 14  # [DN] max(R,G,B) − min(R,G,B) of a coloured plate pixel
    min_saturation: float = 0.42  # chroma / max(R,G,B) of a coloured plate pixel
    # One mask per window of hues, so that a cable or pipe of another colour across a
    # plate lies in another window and does not merge with it
    hue_window: int = 20  # [OpenCV hue units, 2° each] width of a hue window
    hue_step: int = 10  # [OpenCV hue units] windows start this far apart (overlapping)
    min_mask_px: int = 12  # [half-res px] fewer candidate pixels: nothing to look at
    # White plates: low chroma, much brighter than the background
    white_max_saturation: float = 0.3  # chroma / max(R,G,B) of a white plate pixel
    white_contrast: float = 1.45  # min(R,G,B) / background of min(R,G,B)
    white_min_level: int = 40  # [DN] darkest min(R,G,B) a white plate pixel may have
    white_window_px: int = 31  # [half-res px] background window (odd)
    # The background is estimated on a copy white_background_scale times smaller per
    # side, opened by a square of white_background_open_px (its pixels) to remove small
    # bright things (plates, lamps, bolts) that would raise their own background
    white_background_scale: int = 4
    white_background_open_px: int = 5
    # Mask morphology [half-res px, square sides]: a hue window's mask is closed over
    # one-pixel gaps; the white mask is closed over a plate's text strokes and border
    # line, then opened to cut thin bridges to bright wall; the coloured candidates'
    # insides, dilated, are taken out of the white mask (white inside a coloured plate is
    # its text or border line)
    coloured_close_px: int = 3
    white_close_px: int = 5
    white_open_px: int = 3
    coloured_inside_margin_px: int = 5

    # --- Region shape filter (regions.py) ------------------------------------------------
    min_height_px: float = 5.0  # shorter plates are too small to read or to fix on
    min_width_px: float = 12.0
    min_area_px: float = 60.0  # [px²] of the silhouette
    min_contour_points: int = 8  # a region outline of fewer boundary points is a speck
    # the bounding box's height check takes this × min_height_px (the mask can stop at
    # the border line, short of the plate's edge)
    box_height_slack: float = 0.8
    min_elongation: float = 1.2  # width / height in the image (2.7:1 plates seen at ~63°)
    max_elongation: float = 14.0
    # the rotated bounding box of a trapezoid is less elongated than the trapezoid
    rect_elongation_slack: float = 0.85  # × min_elongation, the box's elongation check
    # a region's rough quad (a few px off) passes with these × the size and the least
    # elongation
    loose_size_slack: float = 0.75
    loose_elongation_slack: float = 0.85
    # silhouette area / convex hull area, and / fitted quad area (and the inverse): the
    # text and a white border line notch a coloured plate's mask deeply, dirt frays it
    min_solidity: float = 0.55
    min_quad_fill: float = 0.6
    white_min_quad_fill: float = 0.6
    # Two halves of a plate cut by a thin occluder (a cable, a pipe) are joined when they
    # share this much of their rows and differ in height by at most this share
    bridge_overlap: float = 0.6  # × the shorter half's height
    bridge_height_ratio: float = 0.35  # × the taller half's height
    bridge_min_area: float = 0.5  # × min_area_px, the least area of a half
    # A white region is thresholded again (Otsu) in a window reaching its height beyond
    # its bounding box, at least resegment_margin_min_px [half-res px], and opened by a
    # square of resegment_open_px; the outline replaces its mask outline only if it keeps
    # at least resegment_min_share of the region's area (else it broke into pieces) and
    # at most resegment_max_growth × it (else it swallowed its surroundings)
    resegment_margin_min_px: int = 3
    resegment_open_px: int = 3
    resegment_min_share: float = 0.5
    resegment_max_growth: float = 2.5
    # An upright bar of the plate's colour (a pipe down the wall) across or beside a
    # region: columns this × the region's typical column height are cut back ...
    bar_height_ratio: float = 1.8
    bar_min_plate_px: int = 8  # [half-res px] ... if the typical column is this tall ...
    bar_min_plate_share: float = 0.5  # ... and this share of the columns is left to fit
    # Rough corners: a polygon simplification of the region's convex hull, with these
    # tolerances (× the hull's perimeter) tried in order until one gives four vertices
    quad_simplify_eps: tuple[float, ...] = (0.02, 0.035, 0.05, 0.08)
    # Each side of the rough quad is then a line fitted to the boundary points within
    # side_fit_band_px of it [half-res px], between these shares of its length (off the
    # corners); a corner of the fitted lines farther than side_fit_max_move_px from the
    # rough one is a fit gone astray (the rough corner stays)
    side_fit_band_px: float = 1.5
    side_fit_span: tuple[float, float] = (0.15, 0.85)
    side_fit_max_move_px: float = 3.0
    # the plate's colour: the median of the region's mask pixels, unknown under this many
    min_colour_px: int = 4
    # Candidates that overlap this much (IoU) are one object: the biggest goes on, its
    # quad's area weighed by its fill (region / quad area, or the inverse) to this power
    same_object_iou: float = 0.6
    same_object_fill_power: float = 2.0

    # --- Text and ink tests (ink.py) -----------------------------------------------------
    # A pixel is ink where it is darker than ink_dark_ratio × the patch's paper level,
    # the ink_paper_quantile of its levels
    ink_dark_ratio: float = 0.55
    ink_paper_quantile: float = 0.9
    white_min_ink: float = 0.04  # share of dark (text, border) pixels inside a white plate
    white_max_ink: float = 0.6
    ink_min_spread: float = 0.5  # text spans at least this share of the plate's width
    ink_patch_h: int = 12  # [px] a white candidate's inside, rectified, to look for text
    ink_patch_w: int = 48
    # Each test reads the quad shrunk by this share towards its centre (off the border
    # line): the ink test, the marks test, the characters test
    ink_shrink: float = 0.1
    mark_shrink: float = 0.12
    char_shrink: float = 0.08
    # Before any fitting, a white region's bounding box [half-res] must hold at least
    # ink_box_min_px pixels, ink_box_share × white_min_ink of ink, spread along
    # ink_box_spread × ink_min_spread of its width (a loose box: wall around the plate)
    ink_box_min_px: int = 8
    ink_box_share: float = 0.5
    ink_box_spread: float = 0.8
    # After the first refinement, a white region with under this × white_min_ink of ink
    # or this spread is no plate (dropped before the second pass)
    early_ink_share: float = 0.25
    early_ink_spread: float = 0.25
    # Coloured plates: across the middle rows (this share) of the rectified inside, the
    # marked percentile of the colour difference from the plate's colour (their median)
    # exceeds the plain one by mark_min_dn (blank boxes and doors of a plate's colour are
    # plain but for noise and shading)
    mark_middle_rows: float = 0.5
    mark_percentiles: tuple[float, float] = (25.0, 90.0)  # (plain, marked), 0-100
    mark_min_dn: float = 12.0  # [DN]
    mark_patch_h: int = 16  # [px] a coloured candidate's inside, rectified (h, w)
    mark_patch_w: int = 64
    # A white region kept with rough corners must hold a row of character strokes
    char_patch_h: int = 24  # [px] height of the rectified inside read for characters
    char_patch_max_aspect: int = 12  # ... and at most this × char_patch_h wide
    min_characters: int = 3  # sign codes have 4-10 characters; blur merges a few
    # a stroke is stroke_min_height to stroke_max_height × char_patch_h tall and at most
    # stroke_max_aspect × its height wide; the strokes' centres lie within char_line_tol
    # × char_patch_h of their median row
    stroke_min_height: float = 0.33
    stroke_max_height: float = 0.9
    stroke_max_aspect: float = 1.2
    char_line_tol: float = 0.15

    # --- Candidate checks before refinement (verify.py) ----------------------------------
    border_margin_px: float = 1.5  # corners this close to the image edge: truncated
    # a truncated plate's visible part must cover this × min_area_px
    truncated_area_factor: float = 3.0
    truncated_score: float = 0.5  # score of a truncated detection (never feeds PnP)
    rough_score: float = 0.1  # score of a plate whose edges were not refined (below refined)
    # the corner-shift check (max_corner_shift) reads the height as at least this [px]
    corner_shift_min_height_px: float = 4.0
    # A refined detection scores support × exp(−rms / max_edge_rms_px) × min(1, edge
    # contrast / (score_full_contrast × min_edge_contrast))
    score_full_contrast: float = 3.0

    # --- Edge refinement (refine.py) -----------------------------------------------------
    profile_step_px: float = 0.5  # sample spacing along a profile across an edge
    profile_spacing_px: float = 1.5  # between profiles along an edge ...
    min_profiles: int = 8  # ... at least this many per edge ...
    max_profiles: int = 24  # ... and at most this many (long edges get sparser ones)
    profile_end_margin: float = 0.12  # share of an edge's length kept clear at each end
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
    # Room past the edge for the profile to climb onto the plate: this × plate height,
    # within these (a blurred edge rises over pixels)
    climb: float = 0.12
    climb_min_px: float = 2.0
    climb_max_px: float = 5.0
    profile_tail_px: float = 1.0  # [px] the profile runs this far past the climb room
    # [DN] RGB distance plate vs wall for a profile to count (low: dark, dusty frames)
    min_edge_contrast: float = 10.0
    # Colour crossings: the plate's colour near an edge is the mean of the inner samples
    # whose colour lies within plate_near_share × the plate-to-wall distance of the
    # plate's; past the edge the profile gets plate_side_share × contrast onto the plate
    # side
    plate_near_share: float = 0.5
    plate_side_share: float = 0.3
    # Rise crossings: on the plate where the profile is this × contrast off the wall ...
    rise_on_share: float = 0.35
    rise_top_share: float = 0.35  # ... a rise topping out below this × contrast is no edge
    rise_climb_eps: float = 0.03  # ... the climb stops where it grows by less (× contrast)
    # ... after the top the profile stays off the wall (at least rise_stay_share ×
    # contrast and rise_off_floor × min_edge_contrast) for rise_stay × plate height,
    # within these
    rise_stay: float = 0.08
    rise_stay_min_px: float = 2.5
    rise_stay_max_px: float = 5.0
    rise_stay_share: float = 0.15
    rise_off_floor: float = 0.5
    rise_attempts: int = 4  # rises tried per profile, outside in
    # Choosing between the colour line and the rise line of an edge
    wall_like_share: float = 0.25  # a sample nearer the wall than this × contrast is wall
    rim_max: float = 0.15  # the rim (strip + border line) is at most this × plate height
    rim_min_px: float = 2.0  # [px] ... or this, where that is more
    rim_wall_share: float = 0.25  # a rim holding more wall-like samples is not a rim
    agree_px: float = 0.75  # colour and rise lines this close agree
    # a colour fit this × more scattered than the rise fit, plus scatter_floor_share ×
    # inlier_floor_px, is untrusted in direction
    scatter_ratio: float = 2.0
    scatter_floor_share: float = 0.5
    transition_px: float = 1.0  # a rise's transition from wall to plate spans about this
    # Line fits: a Huber fit's inliers lie within inlier_sigmas robust sigmas (the
    # median absolute residual × 1.4826) of it, or inlier_floor_px; a fit split into two
    # parallel lines keeps a side holding split_min_share of the points, within
    # split_max × plate height (at least split_min_px) of the whole fit and parallel to
    # it within split_max_deg
    inlier_sigmas: float = 3.0
    inlier_floor_px: float = 0.75
    split_min_share: float = 0.3
    split_max: float = 0.15
    split_min_px: float = 2.0
    split_max_deg: float = 5.0  # [deg]
    # share of an edge's profiles on its fitted line (dirt, a cable, text touching the
    # border line take the rest)
    min_edge_support: float = 0.3
    max_edge_rms_px: float = 1.2  # RMS distance of those edge points to the line
    # The first refinement pass only has to get close: it is accepted with these ×
    # min_edge_support and × max_edge_rms_px; the second pass is judged by them
    first_pass_support: float = 0.7
    first_pass_rms: float = 2.0
    max_corner_shift: float = 0.5  # refinement may move a corner this × plate height

    # --- Overlap suppression (geometry.py) -----------------------------------------------
    max_detections: int = 8  # per frame, best scores first
    suppress_iou: float = 0.3  # detections overlapping this much (IoU) are one plate
    part_inside: float = 0.9  # a detection this much inside a bigger one is a part of it ...
    part_score_ratio: float = 0.4  # ... when the bigger one scores at least this × as well

    # --- Corners from the printed border line (border.py) --------------------------------
    # The line's geometry (minesim/signs/texture.py: BORDER_INSET_FRACTION,
    # BORDER_WIDTH_FRACTION; the texture rounds both to whole texels)
    border_inset: float = 0.04  # × plate height, from the plate's edge to the line
    border_width: float = 0.05  # × plate height, the line's width
    use_border: bool = True  # place the corners from the border line where it is found
    border_min_height_px: float = 12.0  # smaller plates: their line is under a pixel wide
    # Profiles: two stretches per edge (shares of its length, away from the corners where
    # the other edges' lines run), this many profiles each (even: a two-value median),
    # this many samples each, from border_out_px outside the silhouette to border_search
    # × plate height inside it
    border_spans: tuple[tuple[float, float], tuple[float, float]] = ((0.15, 0.5), (0.5, 0.85))
    border_profiles: int = 12
    border_samples: int = 32
    border_out_px: float = 3.0
    border_search: float = 0.2
    # The model's grid search: the wall step within border_e_reach_px of the silhouette
    # line, or further outside by border_snap × height (a silhouette stopped on the line);
    # coarse steps border_e_spacing_px apart (at most border_e_count), refined by
    # ± border_e_fine_px; the border centre on a grid of border_c_step × height, refined
    # on a grid border_c_subdivide times finer, border_c_count steps either side; the blur
    # scale on border_sigmas_px, refined by the factor border_sigma_fine either way; the
    # line's modelled half width at least border_min_half_width_px
    border_e_reach_px: float = 0.6
    border_snap: float = 0.1
    border_e_spacing_px: float = 0.4
    border_e_count: int = 7
    border_e_fine_px: float = 0.2
    border_c_step: float = 0.012
    border_c_count: int = 3
    border_c_subdivide: int = 3
    border_sigmas_px: tuple[float, float, float] = (0.35, 0.6, 1.0)
    border_sigma_fine: float = 1.3
    border_min_half_width_px: float = 0.05
    # Accepting a fitted line: it must leave at most this share of a plain step's
    # residual, show at least this × min_edge_contrast of contrast, and colours a camera
    # can show ([DN], per channel of the wall − plate and line − plate differences)
    border_explained: float = 0.5
    border_min_contrast_share: float = 2.0
    border_max_amplitude: float = 280.0
    # Line centre less wall step, × height: on the top and bottom edges within this of
    # the texture's; on the left and right ones (foreshortened by the view, widened by
    # an edge face) between these
    border_centre_tol: float = 0.025
    border_min_foreshortened: float = 0.02
    border_max_foreshortened: float = 0.15
    # the near side's inset may fall short of the far one's by this share
    border_inset_slack: float = 0.15
    border_max_bias_px: float = 0.5  # silhouette offset carried from top and bottom, at most
    # The border may move a corner this × plate height at most, and must keep the quad's
    # area this much the same (IoU); else the silhouette's corners stay
    border_max_move: float = 0.12
    border_min_iou: float = 0.85
    # [px] 1-σ corner error reported with each detection (feeds PnP's covariance and
    # gates): all four edges on the border line, or some edge from the silhouette (an
    # edge face, blur). Above the typical errors on purpose: PnP must not over-trust fixes.
    border_corner_sigma_px: float = 1.0
    silhouette_corner_sigma_px: float = 2.0

    def __post_init__(self) -> None:
        for name in _FRACTIONS:
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"DetectorParams.{name} must be in (0, 1], got {value}")
        for name in _POSITIVE:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"DetectorParams.{name} must be positive, got {value}")
        for name in _COUNTS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"DetectorParams.{name} must be an integer >= 1, got {value}")
        for name in _LEVELS:
            value = getattr(self, name)
            if not 0 <= value <= 255:
                raise ValueError(f"DetectorParams.{name} must be a level in 0-255, got {value}")
        for low, high in _ORDERED:
            if getattr(self, high) < getattr(self, low):
                raise ValueError(f"DetectorParams.{high} must be >= {low}, got "
                                 f"{getattr(self, high)} < {getattr(self, low)}")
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
                f"{self.max_elongation}] (min_elongation, max_elongation) is empty or "
                "starts below 1"
            )
        if self.white_window_px < 3 or self.white_window_px % 2 == 0:
            raise ValueError(f"DetectorParams.white_window_px must be odd and >= 3, got "
                             f"{self.white_window_px}")
        if self.profile_step_px > 1.0:
            raise ValueError(f"DetectorParams.profile_step_px must be at most 1 px, got "
                             f"{self.profile_step_px}")
        if 180 % self.hue_step or self.hue_window % self.hue_step or self.hue_window > 180:
            raise ValueError(
                f"DetectorParams.hue_step {self.hue_step} must divide 180 and hue_window "
                f"{self.hue_window}, which must be at most 180"
            )
        if self.mark_patch_h < 4 or self.mark_patch_w % 2:
            raise ValueError(f"DetectorParams.mark_patch_h must be >= 4 and mark_patch_w "
                             f"even, got {self.mark_patch_h} x {self.mark_patch_w}")
        if self.border_profiles < 2 or self.border_profiles % 2:
            raise ValueError(f"DetectorParams.border_profiles must be even and >= 2, got "
                             f"{self.border_profiles}")
        if len(self.border_spans) != 2 or not all(
                len(span) == 2 and 0.0 <= span[0] < span[1] <= 1.0
                for span in self.border_spans):
            raise ValueError(f"DetectorParams.border_spans must be two (start, end) shares "
                             f"of an edge with 0 <= start < end <= 1, got {self.border_spans}")
        if not (self.border_sigmas_px
                and all(math.isfinite(s) and s > 0 for s in self.border_sigmas_px)):
            raise ValueError(f"DetectorParams.border_sigmas_px must be positive, got "
                             f"{self.border_sigmas_px}")
        if not self.border_sigma_fine > 1.0:
            raise ValueError(f"DetectorParams.border_sigma_fine must be > 1, got "
                             f"{self.border_sigma_fine}")
        if not 0.0 < self.split_max_deg < 90.0:
            raise ValueError(f"DetectorParams.split_max_deg must be in (0, 90), got "
                             f"{self.split_max_deg}")
        for name in _NON_NEGATIVE:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"DetectorParams.{name} must be >= 0, got {value}")
        if self.rough_score >= self.truncated_score:
            raise ValueError("DetectorParams.rough_score must be below truncated_score "
                             "(rough detections rank below the others)")
        for name in _SHRINKS:
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"DetectorParams.{name} must be in [0, 1), got {value}")
        if not 0.0 <= self.profile_end_margin < 0.5:
            raise ValueError(f"DetectorParams.profile_end_margin must be in [0, 0.5), got "
                             f"{self.profile_end_margin}")
        eps = self.quad_simplify_eps
        if not (eps and all(0.0 < e < 1.0 for e in eps)
                and all(a < b for a, b in itertools.pairwise(eps))):
            raise ValueError(f"DetectorParams.quad_simplify_eps must be increasing "
                             f"tolerances in (0, 1), got {eps}")
        if not (len(self.side_fit_span) == 2
                and 0.0 <= self.side_fit_span[0] < self.side_fit_span[1] <= 1.0):
            raise ValueError(f"DetectorParams.side_fit_span must be (start, end) shares of a "
                             f"side with 0 <= start < end <= 1, got {self.side_fit_span}")
        if not (len(self.mark_percentiles) == 2
                and 0.0 <= self.mark_percentiles[0] < self.mark_percentiles[1] <= 100.0):
            raise ValueError(f"DetectorParams.mark_percentiles must be (plain, marked) with "
                             f"0 <= plain < marked <= 100, got {self.mark_percentiles}")
        if not self.resegment_max_growth >= 1.0:
            raise ValueError(f"DetectorParams.resegment_max_growth must be >= 1, got "
                             f"{self.resegment_max_growth}")


# Field names by the range they must lie in (checked by DetectorParams.__post_init__).
_FRACTIONS = (
    "saturated_fraction", "max_candidate_fraction", "min_saturation", "white_max_saturation",
    "rect_elongation_slack", "loose_size_slack", "loose_elongation_slack", "min_solidity",
    "min_quad_fill", "white_min_quad_fill", "bridge_overlap", "bridge_height_ratio",
    "resegment_min_share", "same_object_iou", "ink_dark_ratio", "white_min_ink",
    "white_max_ink", "ink_min_spread", "early_ink_share", "early_ink_spread", "truncated_score",
    "rough_score", "outward_search", "inward_search", "wall_band", "climb", "plate_side_share",
    "rise_on_share", "rise_top_share", "rise_climb_eps", "rise_stay", "rise_stay_share",
    "wall_like_share", "rim_max", "rim_wall_share", "split_min_share", "split_max",
    "min_edge_support", "first_pass_support", "suppress_iou", "part_inside", "part_score_ratio",
    "border_search", "border_snap", "border_c_step", "border_explained", "border_centre_tol",
    "border_min_foreshortened", "border_max_foreshortened", "border_max_move", "border_min_iou",
    "box_height_slack", "bridge_min_area", "bar_min_plate_share", "ink_paper_quantile",
    "ink_box_share", "ink_box_spread", "mark_middle_rows", "stroke_min_height",
    "stroke_max_height", "char_line_tol", "plate_near_share", "rise_off_floor",
)
_POSITIVE = (
    "noise_neighbour_diff", "white_contrast", "min_height_px", "min_width_px", "min_area_px",
    "bar_height_ratio", "mark_min_dn", "border_margin_px", "truncated_area_factor",
    "profile_step_px", "profile_spacing_px", "outward_search_min_px", "inward_search_min_px",
    "refine_search_px", "wall_band_min_px", "climb_min_px", "min_edge_contrast",
    "rise_stay_min_px", "agree_px", "scatter_ratio", "transition_px", "inlier_floor_px",
    "max_edge_rms_px", "first_pass_rms", "max_corner_shift", "border_min_height_px",
    "border_out_px", "border_e_reach_px", "border_e_spacing_px", "border_e_fine_px",
    "border_min_contrast_share", "border_max_amplitude", "border_max_bias_px",
    "border_corner_sigma_px", "silhouette_corner_sigma_px", "side_fit_band_px",
    "side_fit_max_move_px", "stroke_max_aspect",
    "corner_shift_min_height_px", "score_full_contrast", "rim_min_px",
    "scatter_floor_share", "inlier_sigmas", "split_min_px", "border_min_half_width_px",
)
_NON_NEGATIVE = ("border_inset_slack", "same_object_fill_power", "profile_tail_px")
_COUNTS = (
    "hue_window", "hue_step", "min_mask_px", "white_window_px", "bar_min_plate_px",
    "ink_patch_h", "ink_patch_w", "mark_patch_h", "mark_patch_w", "char_patch_h",
    "min_characters", "min_profiles", "max_profiles", "rise_attempts", "max_detections",
    "border_profiles", "border_samples", "border_e_count", "border_c_count",
    "unusable_grid_step", "noise_row_step", "white_background_scale",
    "white_background_open_px", "coloured_close_px", "white_close_px", "white_open_px",
    "coloured_inside_margin_px", "min_contour_points", "resegment_margin_min_px",
    "min_colour_px", "ink_box_min_px", "char_patch_max_aspect", "border_c_subdivide",
    "resegment_open_px",
)
_ORDERED = (  # (low, high): high must not be below low
    ("outward_search_min_px", "outward_search_max_px"),
    ("inward_search_min_px", "inward_search_max_px"),
    ("wall_band_min_px", "wall_band_max_px"),
    ("climb_min_px", "climb_max_px"),
    ("rise_stay_min_px", "rise_stay_max_px"),
    ("min_profiles", "max_profiles"),
    ("border_min_foreshortened", "border_max_foreshortened"),
    ("stroke_min_height", "stroke_max_height"),
)
# Shares of a quad's corner-to-centre distance it is shrunk by: in [0, 1)
_SHRINKS = ("ink_shrink", "mark_shrink", "char_shrink")
_LEVELS = ("dark_max_level", "saturated_level", "min_chroma", "white_min_level")  # 0-255 DN
