"""The backward-pass stage kernel: fused interpolation and minimization (numba).

For one stage and every state (SOC_i, T_j) in the pruned box the kernel finds

    J_k(i, j) = min_u  c_k(j, u)·dt + J_{k+1}(SOC'(i, u), T'(j, u))

with J_{k+1} interpolated bilinearly, without building state × control arrays. The
inputs are the two halves of the stage, tabulated by the solver:

- SOC side (stage-independent): for each (i, u) the lower grid index ``s_idx`` and the
  weight ``s_w`` of SOC' on the SOC axis, and per row the contiguous range
  ``[u_lo[i], u_hi[i])`` of controls that are feasible and keep SOC' on the grid (SOC'
  decreases monotonically in P_batt, so they form one range);
- T side (per stage): for each (u, j) the lower index ``t_idx`` and weight ``t_w`` of T'
  and the stage cost ``t_cost`` (the big-M where the genset side is infeasible).

Interpolation is done in two steps: for each (i, u), the row J_{k+1}(SOC'(i, u), ·) is
interpolated once over the whole T axis into a small buffer that stays in L1 cache, and
then read at T'(j, u) for every j. The cost-to-go holds a finite big-M ``BIG`` at
infeasible grid states (two padding rows of ``BIG`` take the infeasible SOC side), so a
next state with any interpolation neighbour infeasible gets a value of at least
``w·BIG``; weights are snapped to 0 below 1e-6 of a cell, so every value at or above
``INFEASIBLE`` (= BIG·1e-12) is infeasible and is clamped back to ``BIG``. Ties are
broken deterministically: controls are scanned in increasing index and a later one
replaces the incumbent only if it is lower by more than ``tie_tol``.

:func:`stage_numpy` is the same stage written as plain vectorized numpy (a loop over the
controls, each vectorized over the whole state grid); the benchmark times one against
the other and the tests check that they agree.
"""

from __future__ import annotations

import numba as nb
import numpy as np

BIG = np.float32(1e30)
INFEASIBLE = np.float32(1e18)
WEIGHT_SNAP = 1e-6


@nb.njit(parallel=True, cache=True, boundscheck=False)
def stage_kernel(
    j_next, s_idx, s_w, u_lo, u_hi, t_idx, t_w, t_cost, i0, i1, j0, j1, tie_tol, j_out, pol_out
):
    """One backward stage over rows [i0, i1) and columns [j0, j1); see the module docstring.

    Shapes: j_next float32 [n_soc + 2, n_temp]; s_idx int32 and s_w float32 [n_soc, n_u];
    u_lo, u_hi int32 [n_soc]; t_idx int32, t_w and t_cost float32 [n_u, n_temp];
    j_out float32 [n_soc + 2, n_temp]; pol_out uint16 [n_soc, n_temp].
    Returns the number of (state, control) evaluations.
    """
    n_t = j_next.shape[1]
    big = BIG
    thr = INFEASIBLE
    count = np.zeros(i1 - i0, np.int64)
    for i in nb.prange(i0, i1):
        best = np.empty(n_t, np.float32)
        arg = np.zeros(n_t, np.int32)
        h = np.empty(n_t, np.float32)
        for j in range(n_t):
            best[j] = np.float32(4.0) * big
        lo = u_lo[i]
        hi = u_hi[i]
        for u in range(lo, hi):
            a = s_idx[i, u]
            w = s_w[i, u]
            w1 = np.float32(1.0) - w
            for t in range(n_t):
                h[t] = w1 * j_next[a, t] + w * j_next[a + 1, t]
            for j in range(j0, j1):
                q = t_idx[u, j]
                wt = t_w[u, j]
                v = t_cost[u, j] + (np.float32(1.0) - wt) * h[q] + wt * h[q + 1]
                if v < best[j] - tie_tol:
                    best[j] = v
                    arg[j] = u
        if hi > lo:
            count[i - i0] = (hi - lo) * (j1 - j0)
        for j in range(j0, j1):
            b = best[j]
            if b >= thr:
                j_out[i, j] = big
                pol_out[i, j] = 0
            else:
                j_out[i, j] = b
                pol_out[i, j] = arg[j]
    return count.sum()


PAD = 64  # T-axis width multiple of the stencil kernel's buffers (a whole vector loop)


def padded_width(n_temp: int) -> int:
    """Width of the stencil kernel's padded T axis: ``n_temp`` rounded up to :data:`PAD`."""
    return -(-int(n_temp) // PAD) * PAD


@nb.njit(parallel=True, cache=True, boundscheck=False, nogil=True)
def _stencil_padded(jp, s_idx, s_w, u_lo, u_hi, coef, i0, i1, j0, j1, tie_tol, block, j_out,
                    pol_out):  # fmt: skip
    """:func:`stage_kernel_stencil` on a zero-padded cost-to-go ``jp`` [n_soc + 2, n_tp] and
    padded coefficients ``coef`` [n_u, 4, n_tp] (n_tp a multiple of :data:`PAD`).

    Every inner loop runs over the whole padded width, so that the compiler vectorizes it
    without a scalar remainder; the padding columns carry zero weights and a big-M cost and
    are never written out. The arithmetic, in order, is that of :func:`stage_kernel`.
    """
    n_tp = jp.shape[1]
    big = BIG
    thr = INFEASIBLE
    n_blocks = (i1 - i0 + block - 1) // block
    counts = np.zeros(n_blocks, np.int64)
    nj = j1 - j0
    for bi in nb.prange(n_blocks):
        r0 = i0 + bi * block
        r1 = min(r0 + block, i1)
        nr = r1 - r0
        best = np.empty((block, n_tp), np.float32)
        arg = np.zeros((block, n_tp), np.float32)  # control index, exact below 2**24
        hp = np.zeros(n_tp + 2, np.float32)
        vb = np.zeros(n_tp, np.float32)
        best[:, :] = np.float32(4.0) * big
        ulo = 1 << 30
        uhi = 0
        n_eval = 0
        for r in range(nr):
            lo = u_lo[r0 + r]
            hi = u_hi[r0 + r]
            if hi > lo:
                ulo = min(ulo, lo)
                uhi = max(uhi, hi)
                n_eval += (hi - lo) * nj
        for u in range(ulo, uhi):
            c = coef[u, 0]
            a0 = coef[u, 1]
            a1 = coef[u, 2]
            a2 = coef[u, 3]
            uf = np.float32(u)
            for r in range(nr):
                i = r0 + r
                if u < u_lo[i] or u >= u_hi[i]:
                    continue
                a = s_idx[i, u]
                w = s_w[i, u]
                w1 = np.float32(1.0) - w
                ja = jp[a]
                jb = jp[a + 1]
                for t in range(n_tp):
                    hp[t + 1] = w1 * ja[t] + w * jb[t]
                for j in range(n_tp):
                    vb[j] = c[j] + a0[j] * hp[j] + a1[j] * hp[j + 1] + a2[j] * hp[j + 2]
                b = best[r]
                g = arg[r]
                for j in range(n_tp):
                    v = vb[j]
                    bb = b[j]
                    m = v < bb - tie_tol
                    b[j] = v if m else bb
                    g[j] = uf if m else g[j]
        counts[bi] = n_eval
        for r in range(nr):
            for j in range(j0, j1):
                v = best[r, j]
                if v >= thr:
                    j_out[r0 + r, j] = big
                    pol_out[r0 + r, j] = 0
                else:
                    j_out[r0 + r, j] = v
                    pol_out[r0 + r, j] = np.uint16(arg[r, j])
    return counts.sum()


def pad_cost_to_go(j_next: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``j_next`` copied into a zero-padded [rows, padded_width(n_temp)] float32 buffer."""
    rows, n_t = j_next.shape
    if out is None:
        out = np.zeros((rows, padded_width(n_t)), np.float32)
    out[:, :n_t] = j_next
    return out


def stage_kernel_stencil(
    j_next, s_idx, s_w, u_lo, u_hi, coef, i0, i1, j0, j1, tie_tol, block, j_out, pol_out, jp=None
):
    """:func:`stage_kernel` when no next temperature is more than one cell away.

    Then T'(j, u) lies between T_{j-1} and T_{j+1}, and its interpolation is a three-point
    stencil ``coef[u, 1:4]`` over (j − 1, j, j + 1) with ``coef[u, 0]`` the stage cost:
    contiguous loads that vectorize, instead of gathers. Rows are taken in blocks of
    ``block`` so that each control's T-side row is read once per block (from L1).
    coef: float32 [n_u, 4, n_temp or padded_width(n_temp)]; ``jp`` an optional ready
    buffer of :func:`pad_cost_to_go`. Returns the number of evaluations.
    """
    n_t = j_next.shape[1]
    n_tp = padded_width(n_t)
    if coef.shape[2] != n_tp:
        coef = pad_coefficients(coef, n_tp)
    if jp is None:
        jp = pad_cost_to_go(j_next)
    return _stencil_padded(jp, s_idx, s_w, u_lo, u_hi, coef, i0, i1, j0, j1, tie_tol, block,
                           j_out, pol_out)  # fmt: skip


def pad_coefficients(coef: np.ndarray, width: int) -> np.ndarray:
    """Stencil coefficients widened to ``width`` columns: zero weights, big-M cost."""
    n_u, _, n_t = coef.shape
    out = np.zeros((n_u, 4, width), np.float32)
    out[:, 0] = BIG
    out[:, :, :n_t] = coef
    return out


def stencil_coefficients(t_idx, t_w, t_cost, width=None):
    """The three-point form of the T-side interpolation, or None when some next
    temperature is more than one cell away (then the gather kernel is used).

    ``width`` (at least n_temp) pads the T axis with zero weights and a big-M cost."""
    n_u, n_t = t_idx.shape
    width = n_t if width is None else int(width)
    j = np.arange(n_t, dtype=np.int32)[None, :]
    off = t_idx - j
    feasible = t_cost < INFEASIBLE
    if np.any(feasible & ((off < -1) | (off > 0))):
        return None
    one = np.float32(1.0)
    coef = np.zeros((n_u, 4, width), np.float32)
    coef[:, 0] = BIG
    coef[:, 0, :n_t] = t_cost
    lower = feasible & (off == -1)
    same = feasible & (off == 0)
    coef[:, 1, :n_t] = np.where(lower, one - t_w, 0.0)
    coef[:, 2, :n_t] = np.where(lower, t_w, np.where(same, one - t_w, 0.0))
    coef[:, 3, :n_t] = np.where(same, t_w, 0.0)
    return coef


def stage_numpy(
    j_next, s_idx, s_w, u_lo, u_hi, t_idx, t_w, t_cost, i0, i1, j0, j1, tie_tol, j_out, pol_out
):
    """The same stage as :func:`stage_kernel` in plain vectorized numpy (float32)."""
    rows = slice(i0, i1)
    cols = slice(j0, j1)
    n_rows = i1 - i0
    best = np.full((n_rows, j1 - j0), np.float32(4.0) * BIG, np.float32)
    arg = np.zeros((n_rows, j1 - j0), np.int32)
    lo = u_lo[rows]
    hi = u_hi[rows]
    one = np.float32(1.0)
    tol = np.float32(tie_tol)
    evaluations = 0
    u_first = int(lo.min()) if n_rows else 0
    u_last = int(hi.max()) if n_rows else 0
    for u in range(u_first, u_last):
        active = (lo <= u) & (u < hi)
        if not active.any():
            continue
        a = s_idx[rows, u]
        w = s_w[rows, u][:, None]
        h = (one - w) * j_next[a] + w * j_next[a + 1]  # [rows, n_temp]
        q = t_idx[u, cols]
        wt = t_w[u, cols]
        v = t_cost[u, cols] + (one - wt) * h[:, q] + wt * h[:, q + 1]
        better = active[:, None] & (v < best - tol)
        best = np.where(better, v, best)
        arg = np.where(better, u, arg)
        evaluations += int(active.sum()) * (j1 - j0)
    infeasible = best >= INFEASIBLE
    j_out[rows, cols] = np.where(infeasible, BIG, best)
    pol_out[rows, cols] = np.where(infeasible, 0, arg).astype(np.uint16)
    return evaluations


def axis_index_weight(
    x: np.ndarray, x0: float, dx: float, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower index and weight of x on the uniform axis x0 + dx·[0, n), and an on-grid mask.

    Weights within ``WEIGHT_SNAP`` of a grid point are snapped onto it, so that a next
    state on a grid point does not pick up its infeasible neighbour. The top point gets
    index n − 2 and weight 1.
    """
    f = (np.asarray(x, np.float64) - x0) / dx
    on = (f >= -WEIGHT_SNAP) & (f <= (n - 1) + WEIGHT_SNAP)
    f = np.clip(f, 0.0, n - 1.0)
    i = np.floor(f)
    w = f - i
    up = w > 1.0 - WEIGHT_SNAP
    i = np.where(up, i + 1, i)
    w = np.where(up | (w < WEIGHT_SNAP), 0.0, w)
    top = i >= n - 1
    i = np.where(top, n - 2, i)
    w = np.where(top, 1.0, w)
    return i.astype(np.int32), w, on


def interp_cost_to_go(
    j: np.ndarray, soc_i: np.ndarray, soc_w: np.ndarray, t_i: np.ndarray, t_w: np.ndarray
) -> np.ndarray:
    """Bilinear interpolation of a (padded) float32 cost-to-go in float64, same rule as the
    kernel: any infeasible neighbour with non-zero weight makes the value at least
    ``INFEASIBLE``."""
    jd = j.astype(np.float64, copy=False)
    a = (1.0 - soc_w) * jd[soc_i, t_i] + soc_w * jd[soc_i + 1, t_i]
    b = (1.0 - soc_w) * jd[soc_i, t_i + 1] + soc_w * jd[soc_i + 1, t_i + 1]
    return (1.0 - t_w) * a + t_w * b


@nb.njit(parallel=True, cache=True, boundscheck=False, nogil=True)
def viable_temp_kernel(tv_next, s_idx, s_w, u_lo, u_hi, t_next, temp, t_max, i0, i1, tv_out):
    """One backward stage of the viable T_gen bound over rows [i0, i1).

    ``tv_next[i]`` (float64 [n_soc + 1], a −inf padding row last) is the highest T_gen at
    SOC row i of stage k + 1 from which the end is reachable without breaking a constraint
    of the T side; −inf where none is. For row i, control u moves SOC to SOC'(i, u), whose
    bound is interpolated linearly between its two grid neighbours (the bound is smooth in
    SOC), or taken from the one that has a bound where the other has none (so the viable
    set does not erode by a SOC cell per stage at its edge); the highest T_gen at which u is feasible and
    T'(T_gen, u) stays within that bound is found on the column ``t_next[u]``
    (float64 [n_u, n_temp], T' at the grid temperatures; +inf where u is infeasible at that
    temperature for a reason other than T_gen,max) and interpolated linearly between grid
    points. ``tv_out[i]`` is the largest over the feasible controls, at most ``t_max``.

    The controls are taken from the highest P_batt down (the least genset power, usually
    the coolest next temperature) and the scan of a row stops once its bound reaches
    ``t_max``, which no control can exceed: the maximum is the same in any order.
    """
    n_t = temp.size
    n_s = tv_out.size - 1
    for i in nb.prange(i0, i1):
        best = -np.inf
        for u in range(u_hi[i] - 1, u_lo[i] - 1, -1):
            si = s_idx[i, u]
            if si >= n_s:
                continue
            b = tv_next[si]
            w = s_w[i, u]
            if w > 0.0:
                b1 = tv_next[si + 1]
                if b1 > -np.inf and b > -np.inf:
                    b = (1.0 - w) * b + w * b1
                elif b1 > b:
                    b = b1
            if b == -np.inf:
                continue
            # highest grid temperature with T' <= b, scanned from the top (the bound sits
            # near T_gen,max wherever it matters, so the scan is short)
            j = n_t - 1
            while j >= 0 and not t_next[u, j] <= b:
                j -= 1
            if j < 0:
                continue
            t_star = temp[j]
            lo = t_next[u, j]
            if j + 1 < n_t and np.isfinite(t_next[u, j + 1]) and t_next[u, j + 1] > lo:
                frac = (b - lo) / (t_next[u, j + 1] - lo)
                t_star = temp[j] + min(max(frac, 0.0), 1.0) * (temp[j + 1] - temp[j])
            if t_star > t_max:
                t_star = t_max
            if t_star > best:
                best = t_star
                if best >= t_max:
                    break
        tv_out[i] = best


@nb.njit(cache=True, boundscheck=False, nogil=True)
def feasible_span(j, i, lo, hi):
    """The first and the last column in [lo, hi) of row ``i`` of ``j`` whose value is
    feasible (below ``INFEASIBLE``); (-1, -1) where none is."""
    first = -1
    last = -1
    for t in range(lo, hi):
        if j[i, t] < INFEASIBLE:
            if first < 0:
                first = t
            last = t
    return first, last


@nb.njit(cache=True, boundscheck=False, nogil=True)
def extend_temp_kernel(j, temp, i0, i1, slope):
    """Rows [i0, i1) of ``j`` (float32 [rows, n_temp]) that have feasible cells and big-M
    cells past their feasible T range: those cells get the linear extension of the highest
    (lowest) feasible cell, ``slope`` per kelvin, computed in float64 and clamped at big-M
    before rounding to the array's type (float32 or float64). Cells between the first and
    the last feasible one keep their value."""
    big = np.float64(BIG)
    n_t = j.shape[1]
    for i in range(i0, i1):
        first, last = feasible_span(j, i, 0, n_t)
        if first < 0:
            continue
        j_first = np.float64(j[i, first])
        j_last = np.float64(j[i, last])
        for t in range(first):
            j[i, t] = min(j_first + slope * (temp[first] - temp[t]), big)
        for t in range(last + 1, n_t):
            j[i, t] = min(j_last + slope * (temp[t] - temp[last]), big)


@nb.njit(cache=True, boundscheck=False, nogil=True)
def abs_max_feasible(j):
    """The largest magnitude among the feasible cells (below ``INFEASIBLE``) of ``j``
    (any shape), 0 if there are none."""
    best = 0.0
    for v in j.ravel():
        if v < INFEASIBLE and abs(v) > best:
            best = abs(v)
    return best
