"""The compiled helpers of the receding-horizon DP (:mod:`agents.policies.horizon`): the
T_gen bounds of a horizon, the T side cut to a window of the T axis, and the extension of
a solved box's cost-to-go past its edges."""

from __future__ import annotations

import numba as nb
import numpy as np

from dp_benchmark.kernels import BIG, INFEASIBLE, feasible_span

__all__ = ["extend_box", "slice_tables", "temp_bounds_kernel"]


@nb.njit(cache=True)
def temp_bounds_kernel(lo, hi, loss_lo, loss_hi, a, b, h_t_amb):
    """T' = a·T + b·(h·T0 + P_loss) (Eq. 17, a = 1 − dt·h/C and b = dt/C per stage) stage by
    stage from ``lo[0]``, ``hi[0]`` at the stage's least (``loss_lo``) and largest
    (``loss_hi``) loss."""
    for j in range(loss_lo.size):
        lo[j + 1] = a[j] * lo[j] + b[j] * (h_t_amb + loss_lo[j])
        hi[j + 1] = a[j] * hi[j] + b[j] * (h_t_amb + loss_hi[j])


@nb.njit(cache=True)
def slice_tables(t_idx, t_w, t_cost, c, d, idx_out, w_out, cost_out, first_last):
    """The T side on the whole T axis cut to its columns [c, d): next-T indices shifted to
    the window, a next T off the window made infeasible (big-M), ``first_last`` the first
    and one past the last control feasible somewhere."""
    n_u = t_idx.shape[0]
    n = d - c
    first = n_u
    last = 0
    for u in range(n_u):
        for j in range(n):
            q = t_idx[u, c + j] - c
            w = t_w[u, c + j]
            v = t_cost[u, c + j]
            if v < INFEASIBLE:
                if q == n - 1 and w == 0.0:
                    q = n - 2
                    w = np.float32(1.0)
                if q < 0 or q > n - 2:
                    v = BIG
            if v >= INFEASIBLE:
                q = 0
                w = np.float32(0.0)
                v = BIG
            else:
                if u < first:
                    first = u
                last = u + 1
            idx_out[u, j] = q
            w_out[u, j] = w
            cost_out[u, j] = v
    first_last[0] = first if first < n_u else 0
    first_last[1] = last


@nb.njit(cache=True)
def extend_box(j, i0, i1, j0, j1, n_s, temp, t_max, slope_cell, cells):
    """Fill the cells of the cost-to-go ``j`` past a solved box (rows [i0, i1), columns
    [j0, j1)) that the stage before may read, as the offline DP extends its cost-to-go:

    - along T_gen, in every solved row: past the row's feasible range inside the box, or
      above T_gen,max, the linear penalty of ``slope_cell`` per cell (the offline DP's
      T_gen penalty, :data:`dp_benchmark.solver.T_PENALTY_FACTOR`); past the box's edge
      the row's own slope at the edge (the states there are not reachable; their
      neighbours in the box are, and read them by interpolation);
    - along SOC, ``cells`` rows on either side of the box: each column's slope at the edge.

    Values are clamped at big-M; a row with no feasible cell stays at big-M.
    """
    n_t = j.shape[1]
    big = BIG
    for i in range(i0, i1):
        f, last = feasible_span(j, i, j0, j1)
        if f < 0:
            continue
        g_up = j[i, last] - j[i, last - 1] if last - 1 >= f else np.float32(0.0)
        prev = np.float64(j[i, last])
        for t in range(last + 1, n_t):
            step = slope_cell if (t < j1 or temp[t] > t_max + 1e-9) else g_up
            prev += step
            j[i, t] = min(prev, big)
        g_dn = j[i, f] - j[i, f + 1] if f + 1 <= last else np.float32(0.0)
        prev = np.float64(j[i, f])
        for t in range(f - 1, -1, -1):
            step = slope_cell if t >= j0 else g_dn
            prev += step
            j[i, t] = min(prev, big)
    for r in range(max(i0 - cells, 0), i0):
        for t in range(n_t):
            a = j[i0, t]
            b = j[i0 + 1, t] if i0 + 1 < i1 else a
            if a < INFEASIBLE and b < INFEASIBLE:
                j[r, t] = min(a + (a - b) * (i0 - r), big)
    for r in range(i1, min(i1 + cells, n_s)):
        for t in range(n_t):
            a = j[i1 - 1, t]
            b = j[i1 - 2, t] if i1 - 2 >= i0 else a
            if a < INFEASIBLE and b < INFEASIBLE:
                j[r, t] = min(a + (a - b) * (r - i1 + 1), big)
