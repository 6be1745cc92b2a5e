"""Corners from the printed border line: the last stage, on kept detections.

The line is printed on the front face at a fixed inset and width
(``DetectorParams.border_inset``, ``border_width``: the proportions of
``minesim/signs/texture.py``), so it is free of what biases the silhouette: a plate's edge
face (its thickness, in the plate's colour) beside the front face when seen obliquely,
and blur. Across each half of each edge, the median colour profile is fitted with a model
(wall, plate, the line, plate, blurred; colours solved in closed form, positions by a
grid search, vectorized over the eight half-edges: :func:`_fit_border_models`); the top
and bottom edges go to the line's centre less the texture's offset (a fixed fraction of
the local plate height). Left and right, that offset is foreshortened by the view, which
the image alone does not tell, but the far side shows no edge face: its
silhouette-to-line inset, carried over by the plate's perspective (the homography onto
the rectangle between the two border lines), places the near (taller) side. An edge
whose line is not found with good support (faint, explaining too little of the profile,
out of its range) keeps the silhouette's (:func:`border_refine`). :func:`place_by_border`
applies it to a detection and sets the detection's corner σ.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import expit

from localizer.perception.detect.frame import UInt8Image
from localizer.perception.detect.geometry import (
    NEXT_CORNER,
    line_through,
    meet,
    quad_height,
    quad_iou,
)
from localizer.perception.detect.numeric import squared_norm
from localizer.perception.detect.params import DetectorParams
from localizer.perception.types import PlateDetection
from localizer.types import FloatArray

# The eight stretches the profiles are taken on: two per edge (top, right, bottom, left)
_STRETCH_EDGE = np.repeat(np.arange(4), 2)  # the edge of each stretch
_STRETCH_HORIZONTAL = np.repeat(np.array([True, False, True, False]), 2)


def place_by_border(rgb: UInt8Image, det: PlateDetection, p: DetectorParams) -> PlateDetection:
    """``det`` with its corners placed from the border line (:func:`border_refine`),
    last, on a plate already accepted and kept: the line moves corners by a fraction
    of a pixel to a few (an edge face); a bigger change (over ``border_max_move`` × the
    plate height, or an IoU with the silhouette's quad under ``border_min_iou``) is
    something else, and the silhouette's corners stay. Sets the corner σ the detection
    reports: ``border_corner_sigma_px`` where all four edges were placed from the line,
    else ``silhouette_corner_sigma_px``. Truncated and rough detections are returned as
    they are (σ unknown)."""
    if det.truncated or not det.precise:
        return det
    corners = det.corners_px
    silhouette = replace(det, corner_sigma_px=p.silhouette_corner_sigma_px)
    if not p.use_border:
        return silhouette
    placed, on_border = border_refine(rgb, corners, p)
    move = float(np.max(np.linalg.norm(placed - corners, axis=1)))
    if move > p.border_max_move * quad_height(corners) or (
            quad_iou(placed, corners) < p.border_min_iou):
        return silhouette
    # a corner is as good as the worse of its two edges: only all four on the line
    # make the quad a border-line one
    sigma = p.border_corner_sigma_px if all(on_border) else p.silhouette_corner_sigma_px
    return PlateDetection(placed, score=det.score, corner_sigma_px=sigma)


def border_refine(
    rgb: UInt8Image, corners: FloatArray, params: DetectorParams | None = None
) -> tuple[FloatArray, tuple[bool, bool, bool, bool]]:
    """Corners placed from the printed border line (see the module docstring).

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
    new_lines = [line_through(xy[k], xy[(k + 1) % 4]) for k in range(4)]
    used = [False] * 4

    def shifted(k: int, depth_rel: tuple[float, float]) -> tuple[float, float, float, float]:
        """Edge k's silhouette line moved inwards by ``depth_rel`` × the local height at
        its two ends."""
        (x0, y0), (x1, y1) = xy[k], xy[(k + 1) % 4]
        nx, ny = outward[k]
        d0, d1 = depth_rel[0] * heights[k][0], depth_rel[1] * heights[k][1]
        return line_through((x0 - d0 * nx, y0 - d0 * ny), (x1 - d1 * nx, y1 - d1 * ny))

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
        bias = min(max((offsets[0] + offsets[1]) / 2.0, -p.border_max_bias_px),
                   p.border_max_bias_px) if len(offsets) == 2 else 0.0
        e_right = shifted(1, (bias / heights[1][0],) * 2)
        e_left = shifted(3, (bias / heights[3][0],) * 2)
        quad = [meet(top, b_left), meet(top, b_right),
                meet(bottom, b_right), meet(bottom, b_left)]
        steps = [meet(top, e_left), meet(top, e_right),
                 meet(bottom, e_right), meet(bottom, e_left)]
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
            if 0.0 < inset_far <= inset_near * (1.0 + p.border_inset_slack):
                x = -inset_far if near == 3 else 1.0 + inset_far
                ends = np.array([[x, 0.0], [x, 1.0]], np.float64).reshape(-1, 1, 2)
                back = cv2.perspectiveTransform(ends, np.linalg.inv(G)).reshape(2, 2).tolist()
                if near == 3:
                    back = back[::-1]  # the left edge runs bottom to top
                new_lines[near] = line_through(back[0], back[1])
                new_lines[far] = e_right if far == 1 else e_left
                used[near] = used[far] = True
    out = []
    for k in range(4):
        corner = meet(new_lines[k - 1], new_lines[k])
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
    edges = c[NEXT_CORNER] - c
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
    if min(min(pair) for pair in heights) < p.border_min_height_px:
        return None  # the line is a pixel wide or less: the silhouette is as good
    # Two stretches per edge (border_spans: away from the corners, where the other
    # edges' lines run).
    n_profiles, n_samples = p.border_profiles, p.border_samples
    (t0, t1), t_all, fraction = _layout(p.border_spans, n_profiles, n_samples)
    h_fit = np.array([h0 + (h1 - h0) * t for h0, h1 in heights for t in (t0, t1)])
    # Samples from the wall outside to border_search × height inside, as fractions of
    # the local height (so that the line stays at one sample on a perspective edge).
    out_rel = p.border_out_px / h_fit + p.border_snap
    rel = -out_rel[:, None] + (p.border_search + out_rel)[:, None] * fraction[None, :]
    # border_profiles profiles per stretch, all eight stretches in one remap
    k_all = _STRETCH_EDGE
    h_ends = np.array(heights)[k_all]  # (8, 2)
    h_loc = h_ends[:, :1] + (h_ends[:, 1:] - h_ends[:, :1]) * t_all  # (8, n)
    base = c[k_all][:, None, :] + t_all[..., None] * edges[k_all][:, None, :]  # (8, n, 2)
    depth = rel[:, None, :] * h_loc[..., None]  # (8, n, samples)
    xy = base[:, :, None, :] - depth[..., None] * outward[k_all][:, None, None, :]
    prof = cv2.remap(rgb, xy[..., 0].reshape(-1, n_samples).astype(np.float32),
                     xy[..., 1].reshape(-1, n_samples).astype(np.float32),
                     cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    # the median profile of each stretch: robust to a cable, dirt or a bolt across it
    half = n_profiles // 2  # even: the mean of the two middle values
    pair = np.partition(prof.reshape(8, n_profiles, n_samples, 3),
                        (half - 1, half), axis=1)
    y = (pair[:, half - 1].astype(np.float32) + pair[:, half]) * np.float32(0.5)
    halves = _fit_border_models(y, (rel * h_fit[:, None]).astype(np.float32), h_fit,
                                _STRETCH_HORIZONTAL, p)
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


@functools.cache
def _layout(spans: tuple[tuple[float, float], ...], n_profiles: int, n_samples: int
            ) -> tuple[tuple[float, ...], FloatArray, FloatArray]:
    """The profiles' layout, cached: the centre of each stretch (share of its edge); (8,
    ``n_profiles``) where each profile crosses its edge, stretch by stretch (two per
    edge); (``n_samples``,) the samples' positions along a profile, 0 to 1."""
    centres = tuple(0.5 * (a + b) for a, b in spans)
    t_all = np.tile(np.array([np.linspace(a, b, n_profiles) for a, b in spans]), (4, 1))
    fraction = np.linspace(0.0, 1.0, n_samples)
    t_all.setflags(write=False)
    fraction.setflags(write=False)
    return centres, t_all, fraction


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
    texture's centre offset (± ``border_centre_tol``); the left and right ones to
    [``border_min_foreshortened``, ``border_max_foreshortened``] (the inset foreshortened,
    or widened by an edge face). None where the line explains too little of the profile
    (leaves more than ``border_explained`` of a plain step's residual), is faint (under
    ``border_min_contrast_share`` × ``min_edge_contrast``), at the end of its range, or a
    colour comes out beyond what a camera shows (``border_max_amplitude``)."""
    centre = p.border_inset + 0.5 * p.border_width
    width_share = p.border_width / centre
    n_fits = len(h)
    lo = np.where(horizontal, centre - p.border_centre_tol, p.border_min_foreshortened) * h
    hi = np.where(horizontal, centre + p.border_centre_tol, p.border_max_foreshortened) * h
    yc = (y - y.mean(axis=1, keepdims=True)).astype(np.float32)
    c_step = p.border_c_step * h  # (n,)
    n_c = p.border_c_count

    def search(e_grid: FloatArray, c_grid: FloatArray, sigmas: FloatArray, e_ref: FloatArray
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
        m = c_grid[:, None, :] - e_grid[:, :, None]  # (n, e, c)
        inside = (m >= lo[:, None, None]) & (m <= hi[:, None, None])
        # the line's half width: foreshortened with m, never wider than the texture's
        half = 0.5 * np.minimum(width_share * (c_grid - e_ref[:, None]),
                                p.border_width * h[:, None])
        sse, amplitude, plain = _border_sse(
            yc, x, e_grid, c_grid, np.maximum(half, p.border_min_half_width_px), sigmas,
            p.border_max_amplitude)
        return np.where(inside[..., None], sse, np.inf), amplitude, plain

    rows = np.arange(n_fits)
    # the wall step: near the silhouette line, or up to the border line's width and
    # inset outside it (a silhouette that stopped at the line's inner side)
    reach = p.border_e_reach_px + p.border_snap * h  # (n,)
    n_e = min(int(np.ceil(float(reach.max()) * 2.0 / p.border_e_spacing_px)) + 1,
              p.border_e_count)
    e0 = np.linspace(-reach, np.full(n_fits, p.border_e_reach_px), n_e, axis=1)  # (n, e)
    first_c = lo - reach
    n_c0 = int(np.ceil(float(((hi + p.border_e_reach_px - first_c) / c_step).max()))) + 1
    c0 = first_c[:, None] + c_step[:, None] * np.arange(n_c0)[None, :]
    s0 = np.broadcast_to(np.asarray(p.border_sigmas_px), (n_fits, len(p.border_sigmas_px)))
    sse, _, plain = search(e0, c0, s0, np.zeros(n_fits))
    flat = sse.reshape(n_fits, -1)
    best = np.argmin(flat, axis=1)
    valid = np.isfinite(flat[rows, best])
    ie, ic, isg = np.unravel_index(best, sse.shape[1:])
    e_best = e0[rows, ie]
    # finer, around the coarse optimum
    e_fine = np.array([-p.border_e_fine_px, 0.0, p.border_e_fine_px])
    e1 = e_best[:, None] + e_fine[None, :]
    c_fine = c_step / p.border_c_subdivide
    c1 = c0[rows, ic][:, None] + c_fine[:, None] * np.arange(-n_c, n_c + 1)[None, :]
    s1 = np.asarray(p.border_sigmas_px)[isg][:, None] * np.array(
        [1.0 / p.border_sigma_fine, 1.0, p.border_sigma_fine])[None, :]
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
                         < p.border_min_contrast_share * p.min_edge_contrast)
                      | (explained > p.border_explained)))
    e = e_at + np.array(_vertices(sse[rows, :, jc, js], je,
                                  float(e_fine[1] - e_fine[0])))
    c = c_at + np.array(_vertices(sse[rows, je, :, js], jc, c_fine))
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
    sigmas: FloatArray, limit: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Residual sums of squares (n, e, c, σ) of :func:`_fit_border_models`' model for the
    mean-free profiles ``yc`` (n, samples, 3) over the per-edge grids ``e_grid`` (n, ne),
    ``c_grid`` (n, nc) with line half widths ``half`` (n, nc), ``sigmas`` (n, ns) [px],
    infinite where a colour difference exceeds ``limit`` [DN]; the line's colour contrast
    there; and per edge the least residual of a plain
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
    b11 = squared_norm(b1).transpose(0, 2, 1)[..., None]  # (n, σ, e, 1)
    b22 = squared_norm(b2).transpose(0, 2, 1)[:, :, None, :]  # (n, σ, 1, c)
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
    plain = yy[:, None, None] - squared_norm(b1) / np.maximum(s11, 1e-9)
    return sse, amplitude, plain.reshape(n_fits, -1).min(axis=1)
