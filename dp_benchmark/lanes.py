"""The backward-pass stage kernel with SOC rows as SIMD lanes (kernel ``"lanes"``).

The same stage as :func:`dp_benchmark.kernels.stage_kernel`, with the same operations in
the same order on the same float32 values, so that it gives bit-identical cost-to-go and
policy (the tests check it), computed with the state grid turned on its side: a vector
holds :data:`LANES` consecutive SOC rows at one temperature, not one row's temperatures.

Why it is faster: for one control u and one column j the T side of the stage (the cost
c_k·dt, the next temperature's lower index q and its weight) is one scalar for every SOC
row, so each vector operation serves :data:`LANES` evaluations with no gather on the T
axis; the SOC side is a contiguous load wherever the lanes' next SOC rows are
consecutive (SOC'(i, u) − SOC_i changes by far less than a cell from one row to the
next, so they are, except at the edges of a row's control range; the rest load the rows
one lane at a time). The kernel also sweeps j in increasing order and keeps the row of
J_{k+1}(SOC', ·) it interpolates in registers: when every next temperature lies within
one cell of its grid temperature (q = j − 1 or q = j, which :func:`lane_coefficients`
checks), the pair (h[q], h[q + 1]) is one of the two pairs among h[j − 1], h[j], h[j + 1]
and each step interpolates one new value h[j + 1]. Where the check fails the solver runs
the gather kernel :func:`~dp_benchmark.kernels.stage_kernel` for that stage.

The vector code is written in LLVM IR (numba intrinsics) with plain IEEE float32
operations, no fast-math flags and so no fused multiply-adds: each evaluation is

    h = (1 − w)·J[a, t] + w·J[a + 1, t]          (two products, one sum)
    v = (c + (1 − w_T)·h[q]) + w_T·h[q + 1]

exactly as in the scalar kernels, and the tie rule is theirs: controls in increasing index,
a later one replaces the incumbent only where it is lower by more than ``tie_tol``. A block
runs the controls of all its rows; a lane is updated only by the controls of its own row's
range, so that every lane sees exactly the updates of the scalar kernels.

Data layout: J_{k+1} is copied once per stage into overlapping tiles of
:data:`TILE_WIDTH` SOC rows × (n_temp + 1) temperatures (:func:`build_tiles`), so that a
sweep reads one contiguous block instead of one cache line per temperature from a
[n_soc, n_temp] array; the SOC weights are laid out per lane once per solve
(:func:`lane_tables`) and the T side per stage (:func:`lane_coefficients`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from dp_benchmark.kernels import BIG, INFEASIBLE
from dp_benchmark.tables import SocTables

__all__ = [
    "LANES",
    "TILE_STRIDE",
    "TILE_WIDTH",
    "LaneTables",
    "build_tiles",
    "lane_coefficients",
    "lane_tables",
    "stage_lanes",
    "tile_buffer",
]

LANES = 16  # SOC rows per vector: one 512-bit register of float32
TILE_STRIDE = 32  # first SOC rows of consecutive tiles
TILE_WIDTH = 64  # SOC rows per tile: TILE_STRIDE + LANES + 1 rounded up to a cache line

_F32 = ir.FloatType()
_I64 = ir.IntType(64)
_VEC = ir.VectorType(_F32, LANES)
_IVEC = ir.VectorType(ir.IntType(32), LANES)


@dataclass
class LaneTables:
    """The SOC side per block of :data:`LANES` rows, the same at every stage."""

    weight: np.ndarray  # float32 [n_blocks, n_u, LANES]: s_w of the block's rows, 0 past n_soc
    first: np.ndarray  # int32 [n_blocks, n_u]: s_idx of the block's first row, −1 where
    # the block's next rows are not consecutive (or run past n_soc)


def lane_tables(st: SocTables) -> LaneTables:
    """:class:`LaneTables` of the SOC side ``st`` (rows past n_soc read the padding row)."""
    n_s, n_u = st.s_idx.shape
    n_b = -(-n_s // LANES)
    idx = np.full((n_b * LANES, n_u), n_s, np.int64)
    idx[:n_s] = st.s_idx
    w = np.zeros((n_b * LANES, n_u), np.float32)
    w[:n_s] = st.s_w
    idx = idx.reshape(n_b, LANES, n_u).transpose(0, 2, 1)
    weight = np.ascontiguousarray(w.reshape(n_b, LANES, n_u).transpose(0, 2, 1))
    consecutive = np.all(idx == idx[:, :, :1] + np.arange(LANES), axis=2)
    first = np.where(consecutive, idx[:, :, 0], -1).astype(np.int32)
    return LaneTables(weight, first)


def lane_coefficients(t_idx: np.ndarray, t_w: np.ndarray, t_cost: np.ndarray):
    """The T side of a stage for :func:`stage_lanes`: float32 [n_u, n_temp, 4] holding
    (c, 1 − w_T, w_T, 1 if q = j − 1 else 0), or None when some feasible next temperature
    lies a cell or more from its grid temperature (q − j not in {−1, 0})."""
    n_u, n_t = t_idx.shape
    feasible = t_cost < INFEASIBLE
    off = t_idx - np.arange(n_t, dtype=t_idx.dtype)[None, :]
    if np.any(feasible & ((off < -1) | (off > 0))):
        return None
    out = np.empty((n_u, n_t, 4), np.float32)
    out[..., 0] = t_cost
    out[..., 1] = np.float32(1.0) - t_w
    out[..., 2] = t_w
    out[..., 3] = feasible & (off == -1)  # infeasible pairs: weight 0 on h[j + 1]
    return out


def tile_buffer(n_rows: int, n_temp: int) -> np.ndarray:
    """An empty float32 tile buffer for a cost-to-go of ``n_rows`` rows (padding included)."""
    return np.empty((-(-n_rows // TILE_STRIDE), n_temp + 1, TILE_WIDTH), np.float32)


@nb.njit(parallel=True, cache=True, boundscheck=False, nogil=True)
def build_tiles(j_next, tiles):
    """tiles[k, t, r] = j_next[k·TILE_STRIDE + r, t], big-M past the last row; the extra
    temperature row n_temp is zero (read, with weight 0, past the top of the T axis)."""
    n_rows, n_t = j_next.shape
    for k in nb.prange(tiles.shape[0]):
        for r in range(TILE_WIDTH):
            i = k * TILE_STRIDE + r
            if i < n_rows:
                for t in range(n_t):
                    tiles[k, t, r] = j_next[i, t]
            else:
                for t in range(n_t):
                    tiles[k, t, r] = BIG
            tiles[k, n_t, r] = 0.0


def _data(context, builder, aryty, ary):
    return context.make_array(aryty)(context, builder, ary).data


def _vec_ptr(builder, base, offset):
    return builder.bitcast(builder.gep(base, [offset], inbounds=True), _VEC.as_pointer())


def _splat(builder, x):
    vec = ir.VectorType(x.type, LANES)
    v = builder.insert_element(ir.Constant(vec, None), x, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(v, v, ir.Constant(_IVEC, None))


def _lane_sweep_ir(typingctx, best, arg, src, s_off, stride, dy, weight, w_off, coef, c_off,
                   j0, j1, tie_tol, u, u_lo, u_hi, r0):  # fmt: skip
    """One control ``u`` over columns [j0, j1) for the block of lanes of rows r0 + l.

    J rows: lane l of temperature t reads src[s_off + t·stride + l] (row a) and
    src[s_off + t·stride + dy + l] (row a + 1), weights weight[w_off + l]; the T side is
    coef[c_off + 4·(j − j0) + 0..3] (:func:`lane_coefficients`). best and arg (float32,
    [n_temp, LANES] flat) are updated in place, in the lanes whose control range
    [u_lo[r0 + l], u_hi[r0 + l]) (int32, padded to whole blocks) holds ``u``.
    """
    sig = types.void(best, arg, src, s_off, stride, dy, weight, w_off, coef, c_off, j0, j1,
                     tie_tol, u, u_lo, u_hi, r0)  # fmt: skip

    def codegen(context, builder, signature, args):
        ty = signature.args

        def intp(k):
            return context.cast(builder, args[k], ty[k], types.intp)

        def f32(k):
            return context.cast(builder, args[k], ty[k], types.float32)

        bd, gd, sd = (_data(context, builder, ty[k], args[k]) for k in (0, 1, 2))
        wd, cd = _data(context, builder, ty[6], args[6]), _data(context, builder, ty[8], args[8])
        s_off, stride, dy, w_off, c_off, j0, j1 = (intp(k) for k in (3, 4, 5, 7, 9, 10, 11))
        w = builder.load(_vec_ptr(builder, wd, w_off), align=4)
        w1 = builder.fsub(_splat(builder, ir.Constant(_F32, 1.0)), w)
        tol = _splat(builder, f32(12))
        uf = _splat(builder, f32(13))
        r0 = intp(16)
        ui = _splat(builder, context.cast(builder, args[13], ty[13], types.int32))
        lo_v, hi_v = (
            builder.load(builder.bitcast(builder.gep(_data(context, builder, ty[k], args[k]), [r0],
                                                     inbounds=True), _IVEC.as_pointer()), align=4)
            for k in (14, 15)
        )  # fmt: skip
        active = builder.and_(
            builder.icmp_signed("<=", lo_v, ui), builder.icmp_signed("<", ui, hi_v)
        )

        def h(t):  # (1 − w)·J[a, t] + w·J[a + 1, t], one lane per SOC row
            off = builder.add(s_off, builder.mul(t, stride))
            ja = builder.load(_vec_ptr(builder, sd, off), align=4)
            jb = builder.load(_vec_ptr(builder, sd, builder.add(off, dy)), align=4)
            return builder.fadd(builder.fmul(w1, ja), builder.fmul(w, jb))

        h_lo = cgutils.alloca_once(builder, _VEC)  # h[j − 1]
        h_mid = cgutils.alloca_once(builder, _VEC)  # h[j]
        first = builder.icmp_signed(">", j0, _I64(0))
        builder.store(h(builder.select(first, builder.sub(j0, _I64(1)), j0)), h_lo)
        builder.store(h(j0), h_mid)
        with cgutils.for_range(builder, j1, start=j0) as loop:
            j = loop.index
            lo, mid = builder.load(h_lo), builder.load(h_mid)
            hi = h(builder.add(j, _I64(1)))
            pc = builder.gep(cd, [builder.add(c_off, builder.mul(builder.sub(j, j0), _I64(4)))],
                             inbounds=True)  # fmt: skip
            c, wt1, wt, down = (
                builder.load(builder.gep(pc, [_I64(k)], inbounds=True), align=4) for k in range(4)
            )
            below = builder.fcmp_ordered("!=", down, ir.Constant(_F32, 0.0))
            hq = builder.select(below, lo, mid)
            hq1 = builder.select(below, mid, hi)
            v = builder.fadd(builder.fadd(_splat(builder, c), builder.fmul(_splat(builder, wt1), hq)),
                             builder.fmul(_splat(builder, wt), hq1))  # fmt: skip
            pb = _vec_ptr(builder, bd, builder.mul(j, _I64(LANES)))
            pg = _vec_ptr(builder, gd, builder.mul(j, _I64(LANES)))
            b = builder.load(pb, align=4)
            better = builder.and_(builder.fcmp_ordered("<", v, builder.fsub(b, tol)), active)
            builder.store(builder.select(better, v, b), pb, align=4)
            builder.store(builder.select(better, uf, builder.load(pg, align=4)), pg, align=4)
            builder.store(mid, h_lo)
            builder.store(hi, h_mid)
        return context.get_dummy_value()

    return sig, codegen


_lane_sweep: Any = intrinsic(_lane_sweep_ir)


@nb.njit(parallel=True, cache=True, boundscheck=False, nogil=True)
def _stage_lanes(tiles, j_next, s_idx, weight, first, u_lo, u_hi, coef, i0, i1, j0, j1,
                 tie_tol, j_out, pol_out):  # fmt: skip
    """:func:`stage_lanes` on ready tiles, with ``u_lo``, ``u_hi`` padded to whole blocks
    (empty ranges past n_soc)."""
    n_t = j_next.shape[1]
    n_s = s_idx.shape[0]
    pad = j_next.shape[0] - 2  # J's first big-M padding row
    n_u = first.shape[1]
    rows_t = tiles.shape[1]
    big = BIG
    thr = INFEASIBLE
    b0 = i0 // LANES
    n_b = (i1 + LANES - 1) // LANES - b0
    counts = np.zeros(n_b, np.int64)
    nj = j1 - j0
    src = tiles.ravel()
    cflat = coef.ravel()
    wflat = weight.ravel()
    for bi in nb.prange(n_b):
        blk = b0 + bi
        r0 = blk * LANES
        best = np.empty(n_t * LANES, np.float32)
        arg = np.zeros(n_t * LANES, np.float32)  # control index, exact below 2**24
        rows = np.zeros((n_t + 1) * 2 * LANES, np.float32)  # lanes' J rows, one at a time
        best[:] = np.float32(4.0) * big
        ulo = 1 << 30
        uhi = 0
        n_eval = 0
        for r in range(LANES):
            i = r0 + r
            if i0 <= i < i1 and u_hi[i] > u_lo[i]:
                ulo = min(ulo, u_lo[i])
                uhi = max(uhi, u_hi[i])
                n_eval += (u_hi[i] - u_lo[i]) * nj
        for u in range(ulo, uhi):
            a0 = first[blk, u]
            w_off = (blk * n_u + u) * LANES
            c_off = (u * n_t + j0) * 4
            if a0 >= 0:
                k = a0 // TILE_STRIDE
                s_off = k * rows_t * TILE_WIDTH + a0 - k * TILE_STRIDE
                _lane_sweep(best, arg, src, s_off, TILE_WIDTH, 1, wflat, w_off, cflat, c_off,
                            j0, j1, tie_tol, u, u_lo, u_hi, r0)  # fmt: skip
            else:
                for r in range(LANES):
                    i = r0 + r
                    a = s_idx[i, u] if i < n_s else pad
                    for t in range(n_t):
                        rows[t * 2 * LANES + r] = j_next[a, t]
                        rows[t * 2 * LANES + LANES + r] = j_next[a + 1, t]
                _lane_sweep(best, arg, rows, 0, 2 * LANES, LANES, wflat, w_off, cflat, c_off,
                            j0, j1, tie_tol, u, u_lo, u_hi, r0)  # fmt: skip
        counts[bi] = n_eval
        for r in range(LANES):
            i = r0 + r
            if i0 <= i < i1:
                for j in range(j0, j1):
                    v = best[j * LANES + r]
                    if v >= thr:
                        j_out[i, j] = big
                        pol_out[i, j] = 0
                    else:
                        j_out[i, j] = v
                        pol_out[i, j] = np.uint16(arg[j * LANES + r])
    return counts.sum()


def stage_lanes(j_next, s_idx, lt: LaneTables, u_lo, u_hi, coef, i0, i1, j0, j1, tie_tol,
                j_out, pol_out, tiles=None):  # fmt: skip
    """One backward stage over rows [i0, i1) and columns [j0, j1), bit-identical to
    :func:`~dp_benchmark.kernels.stage_kernel` on the same tables.

    Args:
        j_next: float32 [n_soc + 2, n_temp], J_{k+1} with its two big-M padding rows.
        s_idx: int32 [n_soc, n_u], the SOC side's lower indices (``SocTables.s_idx``).
        lt: :func:`lane_tables` of the same SOC side.
        u_lo, u_hi: int32 [n_soc], each row's control range at this stage.
        coef: :func:`lane_coefficients` of this stage's T side (not None).
        tie_tol: float32 tie tolerance.
        j_out, pol_out: float32 [n_soc + 2, n_temp] and uint16 [n_soc, n_temp], written on
            the box.
        tiles: a :func:`tile_buffer` to reuse (filled here from ``j_next``).

    Returns the number of (state, control) evaluations, counted as the other kernels do.
    """
    n_rows, n_t = j_next.shape
    if tiles is None:
        tiles = tile_buffer(n_rows, n_t)
    build_tiles(j_next, tiles)
    n_pad = lt.first.shape[0] * LANES
    lo = np.zeros(n_pad, np.int32)
    hi = np.zeros(n_pad, np.int32)
    lo[: u_lo.size] = u_lo
    hi[: u_hi.size] = u_hi
    return _stage_lanes(tiles, j_next, s_idx, lt.weight, lt.first, lo, hi, coef, i0, i1, j0, j1,
                        np.float32(tie_tol), j_out, pol_out)  # fmt: skip
