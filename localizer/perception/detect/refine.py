"""Edge refinement: sub-pixel plate edges from colour profiles across a rough quad.

:func:`refine_quad` samples colour profiles across each edge of a quad (at full
resolution, outside inwards: a band of wall, the search zone, room to climb onto the
plate), finds two edge estimates per profile, fits a robust line per estimate and edge,
chooses one line per edge, and returns the corners where adjacent lines meet:

* :func:`_colour_crossings`: where the colour turns from the wall's to the plate's
  (never fooled by mortar lines or shadows, which are not the plate's colour);
* :func:`_rise_crossings`: where the colour leaves the wall's (precise at a thin rim of
  background blended with the border line);
* :func:`_choose_edge_line`: the rise line where it is the colour line's rim, else the
  colour line;
* :func:`_fit_edge_line`: a robust line through an edge's points, split in two where
  they lie on the plate's edge and the border line's inner side.

The detector runs it twice (the second pass from the first's result, so that the
profiles cross each edge square on).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from localizer.perception.detect.frame import UInt8Image
from localizer.perception.detect.geometry import EDGE_INDEX, NEXT_CORNER, meet, quad_height
from localizer.perception.detect.numeric import clamp, colour_distance, median
from localizer.perception.detect.params import DetectorParams
from localizer.types import FloatArray

_LineFit = tuple[float, float, float, float, float, int]  # x0, y0, vx, vy, RMS, inliers


@dataclass(frozen=True, slots=True)
class EdgeFit:
    """Result of :func:`refine_quad`."""

    corners_px: FloatArray  # (4, 2) TL, TR, BR, BL
    support: float  # least share, over the four edges, of profiles on the fitted line
    rms_px: float  # largest RMS distance of an edge's points to its line
    contrast: float  # median colour distance plate vs wall at the edges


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
    lie [px]; by default the candidate search of ``params``. None when an edge cannot be
    found, or is found with less than ``min_edge_support`` or more than ``max_edge_rms_px``.
    """
    p = params or DetectorParams()
    quad = np.asarray(quad, dtype=np.float64)
    height = max(quad_height(quad), 1.0)
    if search_px is None:
        out_reach = clamp(p.outward_search * height, p.outward_search_min_px,
                           p.outward_search_max_px)
        inward = clamp(p.inward_search * height, p.inward_search_min_px,
                        p.inward_search_max_px)
    else:
        out_reach, inward = (float(v) for v in search_px)
    band = clamp(p.wall_band * height, p.wall_band_min_px, p.wall_band_max_px)
    # Outside → inside: wall band, search zone, room for the rise past the edge.
    climb_px = clamp(p.climb * height, p.climb_min_px, p.climb_max_px)
    offsets = np.arange(out_reach + band, -inward - climb_px - p.profile_tail_px - 1e-9,
                        -p.profile_step_px)
    # All profiles of the four edges in one remap: (profiles, samples, xy).
    edges = quad[NEXT_CORNER] - quad
    lengths = np.sqrt((edges * edges).sum(axis=1))
    if lengths.min() < 2.0:
        return None
    counts = [int(min(max(length / p.profile_spacing_px, p.min_profiles), p.max_profiles))
              for length in lengths.tolist()]
    edge_of = np.repeat(EDGE_INDEX, counts)  # the edge of each profile
    # away from the corners
    ts = np.concatenate([_profile_ts(n, p.profile_end_margin) for n in counts])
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
    distance = colour_distance(profiles, wall)  # (profiles, samples)
    plate_level = colour_distance(plate, wall[:, 0, :])
    stay_px = clamp(p.rise_stay * height, p.rise_stay_min_px, p.rise_stay_max_px)
    colour_at, colour_ok, contrast = _colour_crossings(
        profiles, wall, plate, offsets, (out_reach, inward), climb_px, p, distance)
    rise_at, rise_ok, _ = _rise_crossings(
        distance, offsets, (out_reach, inward), climb_px, stay_px, plate_level, p)
    wall_like = distance < (p.wall_like_share * contrast)[:, None]
    # Edge points of every profile at once (an edge's rows share its normal).
    colour_points = base + colour_at[:, None] * outward
    rise_points = base + rise_at[:, None] * outward

    lines, supports, rmses = [], [], []
    start = 0
    rim_px = max(p.rim_min_px, p.rim_max * height)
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
        corner = meet(lines[k - 1], lines[k])
        if corner is None:
            return None
        corners.append(corner)
    return EdgeFit(np.array(corners), float(min(supports)), float(max(rmses)),
                   median(contrast))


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
    is straight, parallel to the colour line (within ``split_max_deg``), outside it by no
    more than a rim's width (``rim_px``), and the band between them is no wall (at most
    ``rim_wall_share`` of it wall-like), or the two agree (``agree_px``); else the colour
    line.
    """
    split = max(p.split_min_px, p.split_max * height)
    max_rms = p.max_edge_rms_px
    fits: list[_LineFit | None] = []
    for points, ok, _ in (colour, rise):
        n_ok = int(np.count_nonzero(ok))
        fits.append(_fit_edge_line(points[ok], normal, max_rms, split, p)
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
    cos_split = math.cos(math.radians(p.split_max_deg))
    # > 0: the rise line is outside
    gap = (rise_fit[0] - colour_fit[0]) * nx + (rise_fit[1] - colour_fit[1]) * ny
    parallel = abs(rise_fit[2] * colour_fit[2] + rise_fit[3] * colour_fit[3]) >= cos_split
    # A colour line scattered over both sides of a thin rim has no direction to speak of.
    parallel |= (colour_fit[4]
                 > p.scatter_ratio * rise_fit[4] + p.scatter_floor_share * p.inlier_floor_px)
    if parallel and abs(gap) <= p.agree_px:
        return rise_fit
    if not (parallel and 0.0 < gap <= rim_px):
        return colour_fit
    # The band between the two lines, on the profiles where both found the edge.
    _, colour_ok, colour_at = colour
    _, rise_ok, rise_at = rise
    both = colour_ok & rise_ok
    # (short of the rise's own transition, which is partly wall by nature)
    band = ((offsets[None, :] > colour_at[both, None])
            & (offsets[None, :] < rise_at[both, None] - p.transition_px))
    samples = np.count_nonzero(band)
    if samples == 0:
        return rise_fit
    wall_share = np.count_nonzero(band & wall_like[both]) / samples
    return rise_fit if wall_share <= p.rim_wall_share else colour_fit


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
    the profile's inner samples close to ``plate_rgb`` (within ``plate_near_share`` of
    its contrast to the wall). The edge is the outermost zero crossing in the zone after
    which the profile reaches ``plate_side_share`` of the plate's contrast within
    ``reach_px``. ``to_wall``: the profiles' colour distance
    to the wall when the caller has it. Returns (offset at the edge, valid, contrast).
    """
    step = p.profile_step_px
    n_profiles, n_samples, _ = profiles.shape
    rows = np.arange(n_profiles)
    out_reach, inward = search
    contrast_global = colour_distance(plate_rgb[None, :], wall[:, 0, :])
    # The plate's colour near this edge: inner samples close to the plate colour.
    inner = profiles[:, offsets < -inward, :]
    near = colour_distance(inner, plate_rgb) < p.plate_near_share * contrast_global[:, None]
    weight = near[..., None].astype(np.float32)
    count = weight.sum(axis=1)
    local = np.where(count > 0, (inner * weight).sum(axis=1) / np.maximum(count, 1.0),
                     plate_rgb[None, :])
    if to_wall is None:
        to_wall = colour_distance(profiles, wall)
    to_plate = colour_distance(profiles, local[:, None, :])
    score = to_wall - to_plate
    contrast = colour_distance(local, wall[:, 0, :])
    # Crossings from wall side (< 0) to plate side (>= 0), between samples j and j + 1.
    rising = (score[:, :-1] < 0) & (score[:, 1:] >= 0)
    mid = 0.5 * (offsets[:-1] + offsets[1:])
    rising &= ((mid <= out_reach + step) & (mid >= -inward - step))[None, :]
    # ... after which the profile gets well onto the plate side within reach_px.
    reach = max(1, round(reach_px / step))
    best_ahead = _max_ahead(score, reach)
    rising &= best_ahead >= (p.plate_side_share * contrast)[:, None]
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
    (``rise_on_share`` of the plate's contrast, and ``min_edge_contrast``). From there
    the profile climbs to the top of its rise (for at most ``climb_px``: a blurred edge
    rises over pixels); a rise that tops out below ``rise_top_share`` of the plate's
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
    on = excess >= np.maximum(p.min_edge_contrast, p.rise_on_share * contrast)[:, None]
    on &= (offsets >= -inward)[None, :]
    first_searched = int(np.argmax(~band))
    start_from = np.full(n_profiles, first_searched)
    done = np.zeros(n_profiles, bool)
    top = np.zeros(n_profiles, int)
    climb = max(1, round(climb_px / step))
    eps = p.rise_climb_eps * contrast
    stay = max(1, round(stay_px / step))
    low_ahead = _min_ahead(excess, stay)
    off_level = np.maximum(p.rise_off_floor * p.min_edge_contrast,
                           p.rise_stay_share * contrast)[:, None]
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
    top_share = p.rise_top_share * contrast
    for _ in range(p.rise_attempts):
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
    points: FloatArray, outward: list[float], max_rms_px: float, max_split_px: float,
    p: DetectorParams,
) -> _LineFit | None:
    """Robust straight line through an edge's points: (x0, y0, unit direction vx, vy,
    inlier RMS, inliers), or None.

    A Huber fit, then least squares on its inliers (profiles that caught something else
    — a bolt plate, a text stroke, a reflection — are dropped). When the points still
    scatter more than ``max_rms_px``, they may lie on two parallel lines: the plate's
    edge and, just inside it, the inner side of its border line (where a thin rim of
    background was lost). Each side of the first line is then fitted alone, and the
    outer one is kept if it is straight, holds ``split_min_share`` of the points or more,
    and runs parallel to (within ``split_max_deg``) and within ``max_split_px`` of the
    whole fit.
    """
    fit = _robust_line(points, p.inlier_floor_px, p.inlier_sigmas)
    if fit is None or fit[4] <= max_rms_px:
        return fit
    x0, y0, vx, vy = fit[:4]
    nx, ny = outward
    cos_split = math.cos(math.radians(p.split_max_deg))
    outer = (points[:, 0] - x0) * nx + (points[:, 1] - y0) * ny > 0
    for side in (outer, ~outer):
        if np.count_nonzero(side) < max(3, p.split_min_share * len(points)):
            continue
        part = _robust_line(points[side], p.inlier_floor_px, p.inlier_sigmas)
        if part is None or part[4] > max_rms_px:
            continue
        parallel = abs(part[2] * vx + part[3] * vy) >= cos_split
        apart = abs((part[0] - x0) * nx + (part[1] - y0) * ny)
        if parallel and apart <= max_split_px:
            return part
    return fit


def _robust_line(points: FloatArray, floor_px: float, n_sigmas: float) -> _LineFit | None:
    """A Huber line fit, then least squares on its inliers (within ``n_sigmas`` robust
    sigmas of the first fit — the median absolute residual × 1.4826, a normal
    distribution's σ — or ``floor_px``): (x0, y0, vx, vy, inlier RMS, inliers); None under
    3 inliers."""
    # An edge has 8-24 points: the residual arithmetic on plain floats costs less than
    # numpy's per-call overhead.
    vx, vy, x0, y0 = cv2.fitLine(points.astype(np.float32), cv2.DIST_HUBER, 0, 0.01,
                                 0.01).ravel().tolist()
    xy = points.tolist()
    residual = [(x - x0) * vy - (y - y0) * vx for x, y in xy]
    magnitude = [abs(r) for r in residual]
    spread = 1.4826 * sorted(magnitude)[len(magnitude) // 2]
    limit = max(floor_px, n_sigmas * spread)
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


@functools.cache
def _profile_ts(n_profiles: int, end_margin: float) -> FloatArray:
    """Where an edge's ``n_profiles`` profiles cross it (share of its length), evenly
    from ``end_margin`` to 1 − ``end_margin``, cached."""
    ts = np.linspace(end_margin, 1.0 - end_margin, n_profiles)
    ts.setflags(write=False)
    return ts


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
