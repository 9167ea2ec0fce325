"""The backward-pass stage in torch, on the CPU or a CUDA device, in float32 or float64.

:class:`TorchStage` is called like :func:`dp_benchmark.kernels.stage_numpy` (numpy arrays
in, ``j_out`` and ``pol_out`` written in place, the number of evaluations returned), with
the same semantics as the numba kernels: the bilinear interpolation of J_{k+1} written in
the same arithmetic order, the finite big-M ``BIG`` and its clamping at ``INFEASIBLE``, the
pruned box [i0, i1) × [j0, j1), the per-row control range [u_lo, u_hi), and the tie rule
(controls scanned in increasing index, a later one replacing the incumbent only if it is
lower by more than ``tie_tol``). In float32 its arithmetic is the numba kernels' operation
for operation, so that the results agree to the bit where the compiler does not contract
products and sums; in float64 the tables (float32 as tabulated) are widened first and every
operation is done in float64.

Work is cut into blocks of controls × SOC rows (a set number of evaluations per block, so
that memory stays bounded whatever the grid): for each block the values
c_k·dt + J_{k+1}(SOC', T') are formed at once ([controls, rows, columns]), then the tie
rule runs over the block's controls in order. The SOC side is copied to the device once
and kept there; per stage the device receives J_{k+1} and the T side and sends back the
solved rows. The cost-to-go and the policy of every stage stay on the host (in the
backward pass's numpy arrays), where the box extensions, the infeasibility checks and the
forward pass read them.

``compile=True`` hands the block function to ``torch.compile`` (inductor: C++ on the CPU,
Triton on a GPU), which fuses the interpolation and the scan over the block's controls
into one loop per block; the blocks then keep one shape (the whole T axis, padded rows and
controls inactive) so that it compiles once per grid. By default it is used on a GPU, and
on the CPU for solves of at least :data:`CPU_COMPILE_MIN_EVALUATIONS` evaluations: there
it takes some 10 s to compile (less from inductor's disk cache) and then runs about 3 times
as fast as the plain ops on one thread, far more on several (``benchmarks/bench_dp.py``
measures both). Where compiling fails (no C compiler, say) the stage warns and runs the
plain ops.

torch is imported when a :class:`TorchStage` is made, not when this module is.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from dp_benchmark.kernels import BIG, INFEASIBLE

__all__ = ["CPU_COMPILE_MIN_EVALUATIONS", "DTYPES", "TorchStage", "check_device", "scan_block"]

DTYPES = ("float32", "float64")
# A block of controls × rows × columns: controls per block and evaluations per block (each
# of the block's few temporaries holds that many values), on the CPU and on a GPU.
CPU_BLOCK = (16, 1 << 20)
GPU_BLOCK = (64, 1 << 24)
# The solve size (evaluations) from which the CPU stage compiles by default: the compile
# time (about 10 s) is then won back several times over.
CPU_COMPILE_MIN_EVALUATIONS = 2_000_000_000


def scan_block(j, a, w, q, wt, tc, lo, hi, u0, offsets, tol, best, arg):
    """One block of controls × rows of a stage: the tie rule over the block's controls.

    j: the cost-to-go J_{k+1} [n_soc + 2, n_temp]; a, w: the SOC side's lower index and
    weight of SOC' [controls, rows]; q (int64), wt, tc: the T side's lower index, weight
    and stage cost [controls, columns]; lo, hi: the rows' control ranges [1, rows]; u0:
    the block's first control (a 0-d int32 tensor); offsets: 0, 1, ... [controls, 1];
    tol: the tie tolerance (0-d); best, arg: the incumbent value and control of every
    state [rows, columns]. Returns the updated ``best`` and ``arg``.
    """
    import torch

    n_c, n_r = a.shape
    n_t = j.shape[1]
    u = u0 + offsets
    act = (lo <= u) & (u < hi)
    rows = a.reshape(-1)
    w_ = w[:, :, None]
    # J_{k+1}(SOC', ·) over the whole T axis, as the numba kernel's row buffer h
    h = (1 - w_) * j.index_select(0, rows).view(n_c, n_r, n_t)
    h = h + w_ * j.index_select(0, rows + 1).view(n_c, n_r, n_t)
    qi = q[:, None, :].expand(n_c, n_r, q.shape[1])
    v = tc[:, None, :] + (1 - wt)[:, None, :] * h.gather(2, qi)
    v = v + wt[:, None, :] * h.gather(2, qi + 1)
    v = torch.where(act[:, :, None], v, torch.inf)  # never beats the incumbent
    for c in range(n_c):
        vc = v[c]
        better = vc < best - tol
        best = torch.where(better, vc, best)
        arg = torch.where(better, u[c], arg)
    return best, arg


def check_device(device: str) -> None:
    """Refuse a CUDA device that torch does not see: none at all, or ``cuda:N`` past the
    devices it has (``"cpu"`` passes).

    Raises:
        ValueError: naming the device and what torch sees.
    """
    if device == "cpu":
        return
    import torch

    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if not count:
        raise ValueError(f"device {device!r}: this torch build sees no CUDA device")
    index = device.partition(":")[2]
    if index and not (index.isdigit() and int(index) < count):
        raise ValueError(f"device {device!r}: torch sees {count} CUDA device(s), cuda:0 to "
                         f"cuda:{count - 1}")  # fmt: skip


class TorchStage:
    """A backward stage on ``device`` in ``dtype``, called like ``stage_numpy``.

    Args:
        device: a torch device (``"cpu"``, ``"cuda"``, ``"cuda:1"``).
        dtype: ``"float32"`` or ``"float64"``: the arithmetic and the cost-to-go's type
            (``j_next`` and ``j_out`` must be of it).
        block: controls per block and evaluations per block (default :data:`CPU_BLOCK`
            or :data:`GPU_BLOCK`); the evaluations bound the memory a stage uses.
        compile: run the block function through ``torch.compile`` (None: on a GPU, and on
            the CPU when ``evaluations`` reaches :data:`CPU_COMPILE_MIN_EVALUATIONS`).
        threads: torch's intra-op threads on the CPU while a stage runs (None: as set).
        evaluations: the whole solve's evaluations, if known (for the default of
            ``compile``).
    """

    def __init__(
        self,
        device: str = "cpu",
        dtype: str = "float32",
        *,
        block: tuple[int, int] | None = None,
        compile: bool | None = None,
        threads: int | None = None,
        evaluations: int | None = None,
    ) -> None:
        if dtype not in DTYPES:
            raise ValueError(f"unknown dtype {dtype!r}; expected one of {', '.join(DTYPES)}")
        import torch

        check_device(device)
        self.torch = torch
        self.device = torch.device(device)
        self.dtype_name = dtype
        self.dtype = getattr(torch, dtype)
        self.np_dtype = np.dtype(dtype)
        gpu = self.device.type != "cpu"
        self.block = tuple(int(b) for b in (block or (GPU_BLOCK if gpu else CPU_BLOCK)))
        if compile is None:
            compile = gpu or (evaluations or 0) >= CPU_COMPILE_MIN_EVALUATIONS
        self.compiled = bool(compile)
        self.threads = threads
        self.fn: Any = torch.compile(scan_block, dynamic=False) if self.compiled else scan_block
        self._tried = not self.compiled  # whether a compiled block has run yet
        self._soc: tuple[Any, ...] | None = None  # (key, device tensors, block shape)

    def __repr__(self) -> str:
        return (f"TorchStage(device={str(self.device)!r}, dtype={self.dtype_name!r}, "
                f"compile={self.compiled})")  # fmt: skip

    def _soc_side(self, s_idx: np.ndarray, s_w: np.ndarray, j_shape) -> tuple[Any, ...]:
        """The SOC side on the device, [controls, rows], padded by a block of inactive
        rows and controls (index of the big-M padding row, weight 0), with the block's
        shape; copied once per table."""
        key = (s_idx, s_w, tuple(j_shape))
        if self._soc is not None:
            had = self._soc[0]
            if had[0] is s_idx and had[1] is s_w and had[2] == key[2]:
                return self._soc[1:]
        torch = self.torch
        n_s, n_u = s_idx.shape
        n_t = j_shape[1]
        controls = min(n_u, self.block[0])
        rows = min(n_s, max(1, self.block[1] // (controls * n_t)))
        # the first of the cost-to-go's two big-M padding rows
        idx = np.full((n_u + controls, n_s + rows), j_shape[0] - 2, np.int32)
        idx[:n_u, :n_s] = s_idx.T
        wgt = np.zeros((n_u + controls, n_s + rows), self.np_dtype)
        wgt[:n_u, :n_s] = s_w.T
        dev = self.device
        self._soc = (
            key,
            torch.from_numpy(idx).to(dev),
            torch.from_numpy(wgt).to(dev),
            rows,
            controls,
            torch.arange(n_u + controls, dtype=torch.int32, device=dev),
        )
        return self._soc[1:]

    def __call__(
        self, j_next, s_idx, s_w, u_lo, u_hi, t_idx, t_w, t_cost, i0, i1, j0, j1, tie_tol,
        j_out, pol_out,
    ) -> int:  # fmt: skip
        """One backward stage over rows [i0, i1) and columns [j0, j1) (see the module)."""
        if j_next.dtype != self.np_dtype or j_out.dtype != self.np_dtype:
            raise ValueError(
                f"{self!r} needs the cost-to-go in {self.dtype_name}, got {j_next.dtype}"
            )
        torch = self.torch
        if i1 <= i0 or j1 <= j0:
            return 0
        lo = np.asarray(u_lo[i0:i1], np.int64)
        hi = np.asarray(u_hi[i0:i1], np.int64)
        live = hi > lo
        evaluations = int((hi - lo)[live].sum()) * (j1 - j0)
        before = torch.get_num_threads()
        if self.threads is not None and self.device.type == "cpu":
            torch.set_num_threads(self.threads)
        args = (j_next, s_idx, s_w, u_lo, u_hi, t_idx, t_w, t_cost, i0, i1, j0, j1, tie_tol)
        try:
            with torch.inference_mode():
                try:
                    best, arg = self._stage(*args)
                except Exception as err:  # a failed compile: the plain ops from here on
                    if self._tried:
                        raise
                    warnings.warn(
                        f"torch.compile failed ({type(err).__name__}: {err}); the torch "
                        "stage runs its plain ops instead",
                        stacklevel=2,
                    )
                    self.compiled, self.fn = False, scan_block
                    best, arg = self._stage(*args)
                self._tried = True
        finally:
            torch.set_num_threads(before)
        infeasible = best >= INFEASIBLE
        j_out[i0:i1, j0:j1] = np.where(infeasible, BIG, best)
        pol_out[i0:i1, j0:j1] = np.where(infeasible, 0, arg).astype(np.uint16)
        return evaluations

    def _stage(self, j_next, s_idx, s_w, u_lo, u_hi, t_idx, t_w, t_cost, i0, i1, j0, j1,
               tie_tol) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """The stage's blocks on the device: best value and control over [i0, i1) ×
        [j0, j1), back on the host."""
        torch = self.torch
        dev, dt = self.device, self.dtype
        n_s, n_t = s_idx.shape[0], j_next.shape[1]
        sidx, sw, rows, controls, u_all = self._soc_side(s_idx, s_w, j_next.shape)
        # compiled: every block has the same shape (the whole T axis, whole blocks of rows
        # and controls, the padding inactive); eager: the box's columns only
        c0, c1 = (0, n_t) if self.compiled else (j0, j1)
        j = torch.from_numpy(np.ascontiguousarray(j_next)).to(dev)
        pad_u = ((0, controls), (0, 0))
        q = torch.from_numpy(np.pad(t_idx[:, c0:c1].astype(np.int64), pad_u)).to(dev)
        wt = torch.from_numpy(np.pad(t_w[:, c0:c1].astype(self.np_dtype), pad_u)).to(dev)
        tc = np.pad(t_cost[:, c0:c1].astype(self.np_dtype), pad_u, constant_values=BIG)
        tc = torch.from_numpy(tc).to(dev)
        bounds = np.zeros((2, 1, n_s + rows), np.int32)  # padding rows: an empty range
        bounds[0, 0, :n_s], bounds[1, 0, :n_s] = u_lo, u_hi
        lo_d, hi_d = torch.from_numpy(bounds).to(dev)
        # the tie tolerance is held in float32 in both dtypes, as by the numpy stage
        tol = torch.tensor(float(np.float32(tie_tol)), dtype=dt).to(dev)
        width = c1 - c0
        best_all = torch.empty((i1 - i0, width), dtype=dt, device=dev)
        arg_all = torch.empty((i1 - i0, width), dtype=torch.int32, device=dev)
        offsets = u_all[:controls, None]
        lo_h, hi_h = np.asarray(u_lo), np.asarray(u_hi)
        for r0 in range(i0, i1, rows):
            r1 = min(r0 + rows, i1)
            # compiled: the rows past r1 are computed and dropped (the padding inactive)
            rr = slice(r0, r0 + rows) if self.compiled else slice(r0, r1)
            nr = rr.stop - rr.start
            best = torch.full((nr, width), 4.0 * float(BIG), dtype=dt, device=dev)
            arg = torch.zeros((nr, width), dtype=torch.int32, device=dev)
            live = hi_h[r0:r1] > lo_h[r0:r1]
            if live.any():
                u_first = int(lo_h[r0:r1][live].min())
                u_last = int(hi_h[r0:r1][live].max())
                for u0 in range(u_first, u_last, controls):
                    us = slice(u0, u0 + controls)
                    best, arg = self.fn(j, sidx[us, rr], sw[us, rr], q[us], wt[us], tc[us],
                                        lo_d[:, rr], hi_d[:, rr], u_all[u0], offsets, tol,
                                        best, arg)  # fmt: skip
            best_all[r0 - i0 : r1 - i0] = best[: r1 - r0]
            arg_all[r0 - i0 : r1 - i0] = arg[: r1 - r0]
        k0, k1 = j0 - c0, j1 - c0
        return best_all[:, k0:k1].cpu().numpy(), arg_all[:, k0:k1].cpu().numpy()
