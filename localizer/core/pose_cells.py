"""Continuous attractor network (CAN) of pose cells over (x, y, theta): seed Eqs. 3-7.

How this network avoids what the anchor implementations get wrong:

* **Local window, unbounded coordinates.** The cells cover a window of ``n_xy x n_xy`` cells
  around the packet, not a torus of the whole world. The window's centre cell has the world
  pose ``(ix * c + fx, iy * c + fy, theta)``: an integer lattice offset ``(ix, iy)`` plus a
  float remainder ``|f| <= c / 2``. Re-centring the window changes the integers and the
  remainder; it never changes a world coordinate, so coordinates are unbounded and cost is
  fixed.
* **Exact path integration (I_motion, seed Eq. 5).** The commanded displacement moves the
  window with the packet in it: ``translate`` adds to the float remainder and carries whole
  cells into the integer offset. No activity is interpolated, so nothing pins the packet to the
  grid and the gain is exactly ``c_x, c_y, c_theta`` at any speed. The whole packet moves along
  the decoded heading; RatSLAM-style per-layer directions would shrink every step by
  ``exp(-s^2 / 2)`` for a heading spread ``s`` and shear the packet.
* **Packet-centred dynamics.** After every network step the packet's sub-cell centroid offset
  is absorbed into the window pose and the activity is shifted back by the same amount with a
  Fourier phase ramp folded into the recurrent convolution (no extra transform). The packet is
  therefore always symmetric about the centre cell, where a lattice exerts no force on it:
  with no external input the packet does not move at all, and any input moves it by exactly
  the centroid shift the dynamics produce. Kernels are odd-sized and symmetric (offsets
  ``-n/2..n/2`` on the periodic grid, Nyquist bins zeroed).
* **One fused kernel.** Gaussian excitation and global inhibition are linear, so
  ``W = w_E * G - w_I`` is one kernel, applied as one product in the FFT domain per step.
* **Sub-cell inputs.** Every external input is evaluated at the exact world pose of each cell,
  remainder included; the drivable-region raster is bilinearly resampled at the remainder.

Seed Eq. 3, ``tau dA/dt = -A + rho W * sigma(A) + I_ext``, is stepped with ``dt = tau``
(``A <- W * sigma(A) + A_rest + I_ext``, the fixed-point form; ``rho`` is folded into W). The
paper gives neither tau, rho, W nor the sigmoid; see ``PoseCellParams`` for the values chosen.
"""

from __future__ import annotations

from collections import OrderedDict
from functools import lru_cache

import numpy as np
import scipy.fft as sfft
import shapely
from scipy.special import expit

from localizer.core.hd_cells import preferred_directions
from localizer.core.params import PoseCellParams
from localizer.errors import MapError
from localizer.types import DrivableBoundary, FloatArray, wrap_angle


class BoundaryRaster:
    """Outside-the-drivable-region raster on the world cell lattice, cached per tile.

    Lattice node ``(n, m)`` sits at world ``(n * c, m * c)``. Tiles of ``tile_cells`` nodes are
    aligned to half-tile multiples, so any window fits in one tile; a few recent tiles are kept.
    The inside test is shapely's vectorized ``contains_xy`` on the prepared polygon.
    """

    _MAX_TILES = 8

    def __init__(self, boundary: DrivableBoundary, cell_size_m: float, tile_cells: int) -> None:
        polygon = shapely.Polygon(np.asarray(boundary.polygon_xy_m(), dtype=float))
        if not polygon.is_valid:
            # Offset walls can self-intersect at tight inner corners; keep the union of the parts.
            polygon = shapely.make_valid(polygon)
        if polygon.is_empty or polygon.area <= 0.0:
            raise MapError("DrivableBoundary: the left/right walls enclose no area")
        shapely.prepare(polygon)
        self._polygon = polygon
        self._cell = cell_size_m
        self._tile = tile_cells
        self._tiles: OrderedDict[tuple[int, int], FloatArray] = OrderedDict()

    def _nodes(self, x0: int, y0: int, size: int) -> FloatArray:
        """Outside indicator of the lattice nodes ``[x0, x0+size) x [y0, y0+size)``."""
        half = self._tile // 2
        tx, ty = (x0 // half) * half, (y0 // half) * half
        tile = self._tiles.get((tx, ty))
        if tile is None:
            nodes = np.arange(self._tile, dtype=float)
            gx, gy = np.meshgrid(
                (tx + nodes) * self._cell, (ty + nodes) * self._cell, indexing="ij"
            )
            tile = (~shapely.contains_xy(self._polygon, gx, gy)).astype(float)
            self._tiles[(tx, ty)] = tile
            if len(self._tiles) > self._MAX_TILES:
                self._tiles.popitem(last=False)
        else:
            self._tiles.move_to_end((tx, ty))
        return tile[x0 - tx : x0 - tx + size, y0 - ty : y0 - ty + size]

    def outside_fraction(
        self, first_x: int, first_y: int, n: int, frac_x_m: float, frac_y_m: float
    ) -> FloatArray:
        """Fraction outside the region of each window cell, shape ``(n, n)``.

        Window cell ``(i, j)`` is centred at world ``((first_x + i) c + frac_x, (first_y + j) c
        + frac_y)`` with ``|frac| <= c / 2``; values are bilinear between lattice nodes, so the
        boundary sits at its sub-cell position.
        """
        block = self._nodes(first_x - 1, first_y - 1, n + 2)
        u = frac_x_m / self._cell
        if u >= 0.0:
            block = (1.0 - u) * block[1 : n + 1] + u * block[2 : n + 2]
        else:
            block = (1.0 + u) * block[1 : n + 1] - u * block[0:n]
        v = frac_y_m / self._cell
        if v >= 0.0:
            return (1.0 - v) * block[:, 1 : n + 1] + v * block[:, 2 : n + 2]
        return (1.0 + v) * block[:, 1 : n + 1] - v * block[:, 0:n]


def _periodic_offsets(n: int) -> FloatArray:
    """Signed cell offsets of a periodic axis in FFT order: 0, 1, ..., -1."""
    return np.fft.fftfreq(n) * n


@lru_cache(maxsize=8)
def _fused_kernel_hat(params: PoseCellParams) -> np.ndarray:
    """FFT of ``W = w_E * Gaussian - w_I`` on the window (seed Eq. 3), Nyquist bins zeroed."""
    dx = _periodic_offsets(params.n_xy)
    dt = _periodic_offsets(params.n_theta)
    gxy = np.exp(-(dx**2) / (2.0 * params.kernel_sigma_xy_cells**2))
    gt = np.exp(-(dt**2) / (2.0 * params.kernel_sigma_theta_cells**2))
    kernel = params.excitation_weight * gxy[:, None, None] * gxy[None, :, None] * gt[None, None, :]
    kernel -= params.global_inhibition
    kernel_hat = sfft.rfftn(kernel)
    # A sub-cell phase ramp on a Nyquist bin has no real counterpart; W is smooth, drop them.
    kernel_hat[params.n_xy // 2, :, :] = 0.0
    kernel_hat[:, params.n_xy // 2, :] = 0.0
    kernel_hat[:, :, -1] = 0.0
    kernel_hat.setflags(write=False)
    return kernel_hat


@lru_cache(maxsize=8)
def _settled_packet(params: PoseCellParams) -> FloatArray:
    """The activity packet the free network settles to, centred on the window's centre cell.

    Computed once per parameter set on a bare network (grid only, no template yet) seeded with
    a symmetric bump: the free dynamics keep the symmetry, so the packet stays exactly centred.
    """
    net = PoseCellNetwork.__new__(PoseCellNetwork)
    net._init_grid(params)
    r2 = (
        net._cell_offsets_xy[:, None, None] ** 2 / params.cell_size_m**2
        + net._cell_offsets_xy[None, :, None] ** 2 / params.cell_size_m**2
        + net._cell_offsets_theta[None, None, :] ** 2 / params.theta_cell_rad**2
    )
    net.activity = params.resting_potential * 3.0 + 8.0 * np.exp(-r2 / (2.0 * 1.5**2))
    net._packet_cells = np.zeros(3)
    for _ in range(300):
        net.step()
    if float(net.activity.max()) <= 0.0:
        raise ValueError(
            "PoseCellParams: the network does not sustain an activity packet (it decays to rest);"
            " raise excitation_weight or lower global_inhibition"
        )
    support = int((net.activity > 0.0).sum())
    if support > params.n_xy**2 * params.n_theta // 8:
        raise ValueError(
            f"PoseCellParams: the activity packet spreads over {support} cells instead of staying"
            " compact; raise global_inhibition or lower excitation_weight"
        )
    template = net.activity.copy()
    template.setflags(write=False)
    return template


class PoseCellNetwork:
    """The pose-cell CAN in a re-centring local window (see the module docstring).

    ``translate`` is path integration; ``step`` is one network time constant with the external
    inputs of seed Eq. 4 (heading from HD cells, boundary, semantic fix); ``pose`` decodes the
    packet (seed Eq. 7 refined by a local centroid, circular on theta).
    """

    def __init__(self, params: PoseCellParams, boundary: DrivableBoundary | None = None) -> None:
        self._init_grid(params)
        self._template = _settled_packet(params)
        self._template_peak = float(self._template.max())
        self._peak = self._template_peak
        self._boundary = (
            BoundaryRaster(boundary, params.cell_size_m, params.boundary_tile_cells)
            if boundary is not None
            else None
        )
        self.reset(0.0, 0.0, 0.0)

    def _init_grid(self, params: PoseCellParams) -> None:
        self.params = params
        n, nt = params.n_xy, params.n_theta
        self._shape = (n, n, nt)
        self._centre = np.array([n // 2, n // 2, nt // 2])
        self._cell_offsets_xy = (np.arange(n) - n // 2) * params.cell_size_m
        self._cell_offsets_theta = (np.arange(nt) - nt // 2) * params.theta_cell_rad
        self._freqs = (np.fft.fftfreq(n), np.fft.fftfreq(n), np.fft.rfftfreq(nt))
        self._kernel_hat = _fused_kernel_hat(params)
        self._boundary = None
        self._ix = self._iy = 0
        self._fx = self._fy = 0.0
        self._theta = 0.0
        self.lost = False

    # ----------------------------------------------------------------- window bookkeeping
    def reset(self, x_m: float, y_m: float, theta_rad: float) -> None:
        """Put a settled packet exactly at the given world pose (also: relocalization)."""
        c = self.params.cell_size_m
        self._ix, self._iy = round(x_m / c), round(y_m / c)
        self._fx, self._fy = x_m - self._ix * c, y_m - self._iy * c
        self._theta = wrap_angle(theta_rad)
        self.activity = self._template.copy()
        self._packet_cells = np.zeros(3)
        self._peak = float(self._template.max())
        self.lost = False

    def _carry(self) -> None:
        """Move whole cells of the float remainder into the integer window offset."""
        c = self.params.cell_size_m
        if abs(self._fx) > 0.5 * c:
            k = round(self._fx / c)
            self._ix += k
            self._fx -= k * c
        if abs(self._fy) > 0.5 * c:
            k = round(self._fy / c)
            self._iy += k
            self._fy -= k * c

    def translate(self, dx_m: float, dy_m: float, dtheta_rad: float) -> None:
        """Path integration, I_motion of seed Eq. 5: move the packet by exactly this much."""
        self._fx += dx_m
        self._fy += dy_m
        self._theta = wrap_angle(self._theta + dtheta_rad)
        self._carry()

    def heading(self) -> float:
        """Decoded packet heading [rad] (the theta part of ``pose``)."""
        return wrap_angle(self._theta + self._packet_cells[2] * self.params.theta_cell_rad)

    def pose(self) -> tuple[float, float, float]:
        """Decoded packet pose (x [m], y [m], theta [rad]) in the world frame."""
        c = self.params.cell_size_m
        d = self._packet_cells
        return (
            self._ix * c + self._fx + d[0] * c,
            self._iy * c + self._fy + d[1] * c,
            wrap_angle(self._theta + d[2] * self.params.theta_cell_rad),
        )

    @property
    def window_offset(self) -> tuple[int, int]:
        """Integer lattice index of the window's centre cell."""
        return self._ix, self._iy

    @property
    def packet_strength(self) -> float:
        """Peak activity relative to the free packet's (about 1 when healthy, 0 when lost)."""
        return max(0.0, self._peak / self._template_peak)

    # ----------------------------------------------------------------- external inputs
    def _heading_input(self, hd_activity: FloatArray) -> FloatArray:
        """I_heading of seed Eq. 6 over the heading cells.

        ``k_h * mean_i theta_i^HD * exp(-(theta - delta_i)^2 / (2 sigma_theta^2))`` with
        delta_i = 2 pi i / N (seed Eq. A2) and the circular difference. The paper writes a sum;
        the population mean keeps the input's strength independent of N.
        """
        p = self.params
        n_hd = hd_activity.shape[0]
        preferred = preferred_directions(n_hd)
        theta_cells = self._theta + self._cell_offsets_theta
        diff = wrap_angle(theta_cells[:, None] - preferred[None, :])
        tuning = np.exp(-(diff**2) / (2.0 * p.sigma_theta**2))
        return (p.k_h / n_hd) * (tuning @ hd_activity)

    def _semantic_input(self, target: tuple[float, float, float]) -> FloatArray:
        """I_semantic of seed Eq. 11, centred on the fix at its exact sub-cell pose."""
        p = self.params
        c = p.cell_size_m
        x_t, y_t, th_t = target
        ex = (self._ix * c - x_t) + self._fx + self._cell_offsets_xy
        ey = (self._iy * c - y_t) + self._fy + self._cell_offsets_xy
        eth = wrap_angle(self._theta - th_t + self._cell_offsets_theta)
        inv = 1.0 / (2.0 * p.sigma_s**2)
        gx = np.exp(-(ex**2) * inv)
        gy = np.exp(-(ey**2) * inv)
        gt = np.exp(-p.kappa * eth**2 * inv)
        return p.k_s * gx[:, None, None] * gy[None, :, None] * gt[None, None, :]

    def _boundary_input(self) -> FloatArray | None:
        """I_boundary of seed Eq. 12: -k_b on the part of each cell outside the drivable region."""
        if self._boundary is None:
            return None
        n = self.params.n_xy
        half = n // 2
        outside = self._boundary.outside_fraction(
            self._ix - half, self._iy - half, n, self._fx, self._fy
        )
        return -self.params.k_b * outside

    # ----------------------------------------------------------------- dynamics
    def _move_window_onto_packet(self) -> np.ndarray | None:
        """Absorb the packet's centroid offset into the window pose.

        Returns the FFT-domain phase ramp that shifts the activity back onto the centre cell
        (content at centre + d moves to the centre: multiply by exp(+2 pi i k d)), or None.
        """
        d = self._packet_cells
        if not d.any():
            return None
        c = self.params.cell_size_m
        self._fx += d[0] * c
        self._fy += d[1] * c
        self._theta = wrap_angle(self._theta + d[2] * self.params.theta_cell_rad)
        self._carry()
        self._packet_cells = np.zeros(3)
        fx, fy, ft = self._freqs
        return (
            np.exp(2j * np.pi * fx * d[0])[:, None, None]
            * np.exp(2j * np.pi * fy * d[1])[None, :, None]
            * np.exp(2j * np.pi * ft * d[2])[None, None, :]
        )

    def step(
        self,
        hd_activity: FloatArray | None = None,
        semantic_target: tuple[float, float, float] | None = None,
    ) -> None:
        """Advance the network by one time constant with the external inputs of seed Eq. 4.

        ``hd_activity`` are the HD cell activations theta_i^HD (seed Eq. 1) with preferred
        directions 2 pi i / N; ``semantic_target`` is an absolute pose (x, y, theta) to excite
        (seed Eq. 11). The boundary term (seed Eq. 12) applies whenever the network has a
        drivable region. I_motion is ``translate``, applied between steps.
        """
        p = self.params
        phase = self._move_window_onto_packet()
        rates = expit(p.sigmoid_gain * self.activity)  # sigma(A) of seed Eq. 3
        spectrum = sfft.rfftn(rates)
        spectrum *= self._kernel_hat if phase is None else self._kernel_hat * phase
        activity = sfft.irfftn(spectrum, s=self._shape)  # W * sigma(A): one fused kernel
        activity += p.resting_potential
        if hd_activity is not None:
            activity += self._heading_input(hd_activity)[None, None, :]
        boundary_input = self._boundary_input()
        if boundary_input is not None:
            activity += boundary_input[:, :, None]
        if semantic_target is not None:
            activity += self._semantic_input(semantic_target)
        self.activity = activity
        self._decode()

    def settle(
        self,
        semantic_target: tuple[float, float, float],
        hd_activity: FloatArray | None = None,
    ) -> int:
        """Hold a pose fix as I_semantic while the network relaxes; return the steps taken.

        The vehicle is treated as still during the relaxation (a few tau of network time,
        computed at once when the fix arrives). The packet closes a share of the remaining
        x/y gap per step, with some overshoot; it stops once three steps in a row each move
        it by less than ``settle_tolerance_cells``, or after
        ``settle_max_iterations``.
        """
        p = self.params
        quiet = 0
        for iteration in range(1, p.settle_max_iterations + 1):
            self.step(hd_activity, semantic_target)
            if self.lost:
                return iteration
            small = float(np.abs(self._packet_cells).max()) < p.settle_tolerance_cells
            quiet = quiet + 1 if small else 0
            if quiet >= 3:
                return iteration
        return p.settle_max_iterations

    # ----------------------------------------------------------------- decoding (seed Eq. 7)
    def _decode(self) -> None:
        """Peak cell (seed Eq. 7) refined by the activity centroid around it."""
        p = self.params
        a = self.activity
        n, nt = p.n_xy, p.n_theta
        flat = int(a.argmax())
        i, rest = divmod(flat, n * nt)
        j, k = divmod(rest, nt)
        self._peak = float(a.flat[flat])
        if self._peak <= 0.0:  # nothing fires: the packet is gone
            self.lost = True
            self._packet_cells = np.zeros(3)
            return
        r = p.decode_radius_cells
        i0, i1 = max(i - r, 0), min(i + r + 1, n)
        j0, j1 = max(j - r, 0), min(j + r + 1, n)
        block = a[i0:i1, j0:j1]
        if r <= k < nt - r:
            block = block[:, :, k - r : k + r + 1]
        else:  # circular on theta
            block = np.take(block, np.arange(k - r, k + r + 1), axis=2, mode="wrap")
        weights = block - p.decode_floor
        np.maximum(weights, 0.0, out=weights)
        wx = weights.sum(axis=(1, 2))
        wy = weights.sum(axis=(0, 2))
        wt = weights.sum(axis=(0, 1))
        total = float(wx.sum())
        d = np.array(
            [
                i0 - self._centre[0] + float(wx @ np.arange(i1 - i0)) / total,
                j0 - self._centre[1] + float(wy @ np.arange(j1 - j0)) / total,
                k - r - self._centre[2] + float(wt @ np.arange(2 * r + 1)) / total,
            ]
        )
        d[2] = (d[2] + nt / 2) % nt - nt / 2  # circular on theta
        self._packet_cells = d
