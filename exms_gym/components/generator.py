"""Induction generator: equivalent circuit, thermal model and exergy (paper §2.5, App. A).

The 268 kW machine is a three-phase squirrel-cage induction machine run as a generator
(negative slip) under constant V/f control, its shaft coupled directly to the engine.
Each operating point is found from the per-phase equivalent circuit of Appendix A
(Fig. 25): stator branch R1 + jX1, magnetizing branch R_C || jX_M, rotor branch
R2/s + jX2.

Parameters (``generator`` section of the vehicle config):

=============================  ======  ========  ==============================================
Parameter                      Unit    Default   Source
=============================  ======  ========  ==============================================
rated_power_w                  W       268,000   Paper §2 (not applied here; the genset does)
nominal_frequency_hz           Hz      60        Paper Table 2 (ref. [45])
nominal_line_voltage_v         V       460       Paper Table 2 (ref. [45]), line-to-line rms
poles                          --      4         Paper Table 2 (ref. [45])
r1_ohm                         Ohm     0.0088    Paper Table 2 (ref. [45]), stator, at T0
r2_ohm                         Ohm     0.0383    Paper Table 2 (ref. [45]), rotor, at T0
rc_ohm                         Ohm     100       Paper App. A (assumed value)
x1_ohm                         Ohm     0.0431    Paper Table 2 (ref. [45]), at f_nom
x2_ohm                         Ohm     0.0431    Paper Table 2 (ref. [45]), at f_nom
xm_ohm                         Ohm     2.0358    Paper Table 2 (ref. [45]), at f_nom
copper_temp_coeff_per_k        1/K     0.00393   DESIGN §3 (copper)
friction_coeff_nms             N m s   0.06346   Paper Table 2 (ref. [46]), viscous torque
thermal_capacity_j_per_k       J/K     29,126    DESIGN §3 (Table 2 prints 29.126)
heat_transfer_coeff_w_per_k    W/K     54.64     Paper Table 2 (ref. [22])
t_max_c                        °C      130       Paper §3.2 (insulation class B)
=============================  ======  ========  ==============================================

Model (every relation vectorized over broadcast numpy arrays):

- Resistances: R1,2 = R1,2(T0)·[1 + α(T − T0)] (App. A, ref. [56]).
- Pole pairs p = poles/2; synchronous speed ω_sync = 2πf/p (Eq. A1, written with pole
  pairs); slip s = (ω_sync − ω)/ω_sync, negative in generation.
- V/f constant control (Eq. A3): V_phase = (V_nom,line/√3)·f/f_nom. Reading taken here:
  the reactances are inductive, so they scale with the stator frequency,
  X = X_nom·f/f_nom; Table 2 gives them at f_nom.
- Circuit (Eq. A2): I1 = V/Z_tot, E1 = V − (R1 + jX1)·I1, I2 = E1/(R2/s + jX2).
- Powers, motor convention inside the circuit and generator convention outside:
  shaft power in P_mech = τ·ω; friction P_fric = c_fric·ω² (Table 2's c_fric read as a
  viscous torque c_fric·ω, DESIGN §3; the text's c_fric·ω in watts would make friction
  negligible); air-gap conversion P_conv = P_mech − P_fric = −3·I2²·R2·(1 − s)/s;
  electrical output P_elec = −3·Re(V·conj(I1)); losses (Eq. A4) P_SCL = 3·R1·I1²,
  P_RCL = 3·R2·I2², P_iron = 3·E1²/R_C. The energy balance (Eq. 8)
  P_mech − P_elec = P_SCL + P_RCL + P_iron + P_fric holds exactly for the circuit.
- Thermal model (Eq. 10): C·dT/dt = h·(T0 − T) + P_loss.
- Exergy (Eq. 11), with one change: the destruction includes the iron loss,
  X_dest = −T0·(P_SCL + P_RCL + P_iron + P_fric)/T, so that the balance closes (the
  paper's Eq. 11 omits P_iron; its motor Eq. 4 includes it; DESIGN §3).

Solving. The unknown of a point is the slip. With the shaft speed fixed, the stator
frequency follows the slip, f = f0/(1 − s) with f0 = p·ω/(2π), so the solves run on the
rotor-frequency fraction u = −s/(1 − s) = |f_rotor|/f0 ∈ [0, 1), a monotone map of the
generator branch s ∈ (−∞, 0]. Along u the electrical output (or the converted power)
rises from its value at s = 0 to a maximum at the breakdown slip and falls after it.
The breakdown is found for all points at once by a coarse scan of u (once per
speed and temperature, denser when many targets share them) refined by successive
parabolic interpolation with golden-section safeguards; the operating slip by a
safeguarded secant iteration inside the scan's sign-change bracket, between s = 0 and
the breakdown slip, again for all points at once. Points that ask for more than the
breakdown value are returned with ``feasible`` False and the breakdown point's (finite)
values as placeholders.

Example:

>>> from exms_gym.config import load_vehicle_config
>>> cfg = load_vehicle_config()
>>> gen = InductionGenerator(cfg.generator, cfg.reference)
>>> pt = gen.at_electrical_power(188.5, 150e3, 298.15)
>>> bool(pt.feasible), round(float(pt.p_elec_w)), 0.93 < float(pt.efficiency) < 0.96
(True, 150000, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exms_gym.checks import finite as _finite
from exms_gym.checks import positive as _positive
from exms_gym.config import GeneratorConfig, ReferenceConfig

__all__ = ["GeneratorPoint", "InductionGenerator"]

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
_N_SCAN = 8  # coarse samples of u in [0, 1) that bracket the breakdown
_N_SCAN_SHARED = 64  # denser samples where many targets share one (speed, temperature)
_MAX_PARABOLIC = 40  # breakdown refinement steps (convergence comes in ~10)
_U_TOL = 1e-6  # breakdown u tolerance (the power error is second order in it)
_U_MAX = 1.0 - 1e-9  # u = 1 is zero stator frequency
_MAX_ITER = 100  # secant iterations (convergence comes in ~5-10)
_REL_TOL = 1e-12  # power residual, relative to max(|target|, 1 kW)


def _non_negative(name: str, x: object) -> np.ndarray:
    arr = _finite(name, x)
    if np.any(arr < 0.0):
        raise ValueError(f"{name} must be non-negative (minimum given {arr.min()!r})")
    return arr


@dataclass(frozen=True)
class GeneratorPoint:
    """Operating points of the generator; every field is an array of one broadcast shape.

    Powers in W (``p_mech_w`` is shaft power in, ``p_elec_w`` electrical power out),
    currents and voltage are rms phase values in A and V, ``efficiency`` is
    P_elec/P_mech (0 where P_mech = 0). Where ``feasible`` is False the values are the
    breakdown point's (or the zero-slip point's) placeholders, finite but not the
    requested point.
    """

    speed_rad_s: np.ndarray
    torque_nm: np.ndarray
    slip: np.ndarray
    frequency_hz: np.ndarray
    v_phase_v: np.ndarray
    i1_a: np.ndarray
    i2_a: np.ndarray
    p_mech_w: np.ndarray
    p_elec_w: np.ndarray
    p_scl_w: np.ndarray
    p_rcl_w: np.ndarray
    p_iron_w: np.ndarray
    p_fric_w: np.ndarray
    p_loss_w: np.ndarray
    efficiency: np.ndarray
    feasible: np.ndarray


@dataclass(frozen=True)
class _Circuit:
    """Per-point constants of the circuit at a shaft speed and a temperature (flat arrays).

    With u the rotor-frequency fraction: f = f0·(1 − u), s·X2 = −u·x2_0, and
    the admittances scaled by (1 − u) are polynomial in u.
    """

    f0: np.ndarray  # p·ω/(2π), the stator frequency at zero slip, Hz
    r1: np.ndarray  # stator resistance at T, Ohm
    r2: np.ndarray  # rotor resistance at T, Ohm
    x1_0: np.ndarray  # X1 at f0, Ohm
    x2_0: np.ndarray  # X2 at f0, Ohm
    bm_0: np.ndarray  # 1/X_M at f0, S
    v0: np.ndarray  # V_phase at f0, V

    def take(self, idx: np.ndarray) -> _Circuit:
        return _Circuit(*(getattr(self, k)[idx] for k in self.__dataclass_fields__))


def _terms(c: _Circuit, u: np.ndarray, g_c: float):
    """Common pieces: D2 = R2² + (s X2)², Y' = |Y_par·(1 − u)|², W = Z_tot/(1 − u)."""
    one_u = 1.0 - u
    sx2 = u * c.x2_0  # −s·X2 (positive)
    d2 = c.r2 * c.r2 + sx2 * sx2
    g = one_u * g_c - u * c.r2 / d2  # Re(Y_par)·(1 − u)
    b = -c.bm_0 - u * sx2 / d2  # Im(Y_par)·(1 − u)
    y2 = g * g + b * b
    w_re = c.r1 / one_u + g / y2
    w_im = c.x1_0 - b / y2
    w2 = w_re * w_re + w_im * w_im
    return one_u, d2, y2, w_re, w2


def _p_elec(c: _Circuit, u: np.ndarray, g_c: float) -> np.ndarray:
    """Electrical output −3·Re(V·conj(I1)) at rotor-frequency fraction u."""
    one_u, _, _, w_re, w2 = _terms(c, u, g_c)
    return -3.0 * c.v0 * c.v0 * one_u * w_re / w2


def _p_conv(c: _Circuit, u: np.ndarray, g_c: float) -> np.ndarray:
    """Converted power −3·I2²·R2·(1 − s)/s at rotor-frequency fraction u."""
    _, d2, y2, _, w2 = _terms(c, u, g_c)
    return 3.0 * c.v0 * c.v0 * c.r2 * u / (w2 * y2 * d2)


class InductionGenerator:
    """The 268 kW induction generator of the M-ATV genset (module docstring: the model).

    Args:
        cfg: the ``generator`` section of the vehicle config.
        reference: the ``reference`` section (T0).
    """

    def __init__(self, cfg: GeneratorConfig, reference: ReferenceConfig):
        self.cfg = cfg
        self.t0_k = float(reference.t0_k)
        self.pole_pairs = cfg.poles // 2
        f_nom = cfg.nominal_frequency_hz
        self._v_per_hz = cfg.nominal_line_voltage_v / np.sqrt(3.0) / f_nom
        self._x1_per_hz = cfg.x1_ohm / f_nom
        self._x2_per_hz = cfg.x2_ohm / f_nom
        self._xm_per_hz = cfg.xm_ohm / f_nom
        self._g_c = 1.0 / cfg.rc_ohm
        self.c_fric = cfg.friction_coeff_nms
        self.h = cfg.heat_transfer_coeff_w_per_k
        self.c_th = cfg.thermal_capacity_j_per_k
        self.t_max_k = cfg.t_max_c + 273.15

    # ------------------------------------------------------------------ circuit
    def resistances_ohm(self, temp_k) -> tuple[np.ndarray, np.ndarray]:
        """Stator and rotor resistances R1, R2 at ``temp_k`` (App. A)."""
        t = _positive("temp_k", temp_k)
        scale = 1.0 + self.cfg.copper_temp_coeff_per_k * (t - self.t0_k)
        if np.any(scale <= 0.0):
            raise ValueError(
                f"temp_k too low: winding resistance would be non-positive below "
                f"{self.t0_k - 1.0 / self.cfg.copper_temp_coeff_per_k:.2f} K "
                f"(minimum given {t.min()!r})"
            )
        return self.cfg.r1_ohm * scale, self.cfg.r2_ohm * scale

    def _circuit(self, speed: np.ndarray, temp: np.ndarray) -> _Circuit:
        r1, r2 = self.resistances_ohm(temp)
        speed, r1, r2 = (np.ravel(a) for a in np.broadcast_arrays(speed, r1, r2))
        f0 = self.pole_pairs * speed / (2.0 * np.pi)
        return _Circuit(
            f0=f0,
            r1=r1,
            r2=r2,
            x1_0=self._x1_per_hz * f0,
            x2_0=self._x2_per_hz * f0,
            bm_0=1.0 / (self._xm_per_hz * f0),
            v0=self._v_per_hz * f0,
        )

    def _branch(self, c: _Circuit, objective, n_scan: int = _N_SCAN):
        """Knots of the rising (generator) branch of ``objective`` along u, for all points.

        Returns ``(u_knots, p_knots)`` of shape ``(n_scan + 1, n)``: the scan samples
        u_j = j/n_scan up to the best one, then the breakdown point (u_bd, p_bd) repeated,
        so that both rows rise (weakly) along the first axis and the last row is the
        breakdown.
        """
        n = c.f0.size
        u_s = np.append(np.arange(n_scan) / n_scan, _U_MAX)
        p_s = np.empty((u_s.size, n))
        for j, uj in enumerate(u_s):  # a fixed scan of u, each sample over all points
            p_s[j] = objective(c, np.full(n, uj), self._g_c)
        best = np.argmax(p_s[1:-1], axis=0) + 1  # interior: P rises from u = 0
        cols = np.arange(n)
        a, b, cc = u_s[best - 1], u_s[best], u_s[best + 1]
        fa, fb, fc = p_s[best - 1, cols], p_s[best, cols], p_s[best + 1, cols]
        u_bd, p_bd = self._parabolic_max(c, objective, a, b, cc, fa, fb, fc)
        rising = np.arange(u_s.size)[:, None] < best[None, :]
        u_k = np.where(rising, u_s[:, None], u_bd[None, :])
        p_k = np.where(rising, p_s, p_bd[None, :])
        return u_k, p_k

    def _parabolic_max(self, c, objective, a, b, cc, fa, fb, fc):
        """Maximum of a unimodal ``objective`` bracketed by a < b < cc, f(b) >= f(a), f(cc).

        Successive parabolic interpolation, with a golden-section step into the larger
        side whenever the vertex falls outside the bracket, and every third step.
        Returns (u_max, f_max) for all points.
        """
        u_best, f_best = b.copy(), fb.copy()
        pos = np.arange(b.size)
        for it in range(_MAX_PARABOLIC):
            ba, bc = b - a, b - cc
            num = ba * ba * (fb - fc) - bc * bc * (fb - fa)
            den = ba * (fb - fc) - bc * (fb - fa)
            ok = den > 0.0  # a strictly concave triple
            x = b - np.divide(num, 2.0 * den, out=np.zeros_like(num), where=ok)
            conv = ok & (np.abs(x - b) <= _U_TOL) | (cc - a <= _U_TOL)
            u_best[pos], f_best[pos] = b, fb
            if conv.all():
                break
            if conv.any():  # shrink the working set to the open points
                keep = np.flatnonzero(~conv)
                pos, c, x, ok = pos[keep], c.take(keep), x[keep], ok[keep]
                a, b, cc, fa, fb, fc = (v[keep] for v in (a, b, cc, fa, fb, fc))
            wide_right = cc - b > b - a
            golden = np.where(wide_right, b + (1 - _GOLDEN) * (cc - b), b - (1 - _GOLDEN) * (b - a))
            # every third step a golden one, so that a stale end of the bracket moves too
            bad = ~ok | (x <= a) | (x >= cc) | (it % 3 == 2)
            x = np.where(bad, golden, x)
            fx = objective(c, x, self._g_c)
            right = x > b
            better = fx >= fb
            # the new triple: the best point in the middle, its two neighbours around it
            m = better & right  # (b, x, cc)
            np.copyto(a, b, where=m)
            np.copyto(fa, fb, where=m)
            m = better & ~right  # (a, x, b)
            np.copyto(cc, b, where=m)
            np.copyto(fc, fb, where=m)
            np.copyto(b, x, where=better)
            np.copyto(fb, fx, where=better)
            m = ~better & right  # (a, b, x)
            np.copyto(cc, x, where=m)
            np.copyto(fc, fx, where=m)
            m = ~better & ~right  # (x, b, cc)
            np.copyto(a, x, where=m)
            np.copyto(fa, fx, where=m)
        else:  # pragma: no cover - the bracket closes within a few tens of steps
            raise RuntimeError("generator breakdown search did not converge")
        return u_best, f_best

    def _prepare(self, speed, temp, shape, objective):
        """The flat circuit over ``shape`` and the branch knots over ``shape``'s (ω, T) part."""
        shape_st = np.broadcast_shapes(speed.shape, temp.shape)
        c_st = self._circuit(speed, temp)
        # a denser scan narrows every bracket, and costs little when (ω, T) points are few
        shared = np.prod(shape, dtype=float) >= _N_SCAN_SHARED * c_st.f0.size
        u_k, p_k = self._branch(c_st, objective, _N_SCAN_SHARED if shared else _N_SCAN)
        idx = np.ravel(np.broadcast_to(np.arange(c_st.f0.size).reshape(shape_st), shape))
        return c_st.take(idx), u_k, p_k, idx

    def _solve_u(self, c: _Circuit, target: np.ndarray, knots, objective):
        """u on the rising branch with objective(u) = target; (u, feasible), for all points.

        Points above the breakdown come back at the breakdown u, flagged infeasible.
        """
        u_k, p_k, idx_st = knots
        # k = the number of knots below the target (knots rise): a vectorized bisection
        k = np.zeros(target.size, dtype=np.intp)
        top = np.full(target.size, p_k.shape[0], dtype=np.intp)
        for _ in range(int(np.ceil(np.log2(p_k.shape[0] + 1)))):
            mid = (k + top) // 2
            below = p_k[np.minimum(mid, p_k.shape[0] - 1), idx_st] < target
            below &= mid < p_k.shape[0]
            k = np.where(below, mid + 1, k)
            top = np.where(below, top, mid)
        feasible = k < p_k.shape[0]
        hi_j = np.minimum(k, p_k.shape[0] - 1)
        lo_j = np.maximum(hi_j - 1, 0)
        lo, f_lo = u_k[lo_j, idx_st], p_k[lo_j, idx_st] - target
        hi, f_hi = u_k[hi_j, idx_st], p_k[hi_j, idx_st] - target
        tol = _REL_TOL * np.maximum(np.abs(target), 1e3)
        x = np.where(f_lo >= -tol, lo, hi)
        done = ~feasible | (f_lo >= -tol) | (f_hi <= tol)
        u_out = x
        pos = np.flatnonzero(~done)
        lo, hi, f_lo, f_hi = lo[pos], hi[pos], f_lo[pos], f_hi[pos]
        tgt, tl, cc = target[pos], tol[pos], c.take(pos)
        # safeguarded secant: the two latest iterates propose the next one; a proposal
        # outside the sign-change bracket [lo, hi] is replaced by the bracket's midpoint
        xp, fp, xc, fc = lo.copy(), f_lo.copy(), hi.copy(), f_hi.copy()
        u_done, closed = hi.copy(), np.zeros(pos.size, dtype=bool)
        for _ in range(_MAX_ITER):
            if pos.size == 0:
                break
            df = fc - fp
            ok = df != 0.0
            x = xc - np.divide(fc * (xc - xp), df, out=np.zeros_like(df), where=ok)
            inside = ok & (x > lo) & (x < hi)
            x = np.where(inside, x, 0.5 * (lo + hi))
            fx = objective(cc, x, self._g_c) - tgt
            above = fx > 0.0
            below = ~above
            np.copyto(hi, x, where=above)
            np.copyto(f_hi, fx, where=above)
            np.copyto(lo, x, where=below)
            np.copyto(f_lo, fx, where=below)
            xp, fp, xc, fc = xc, fc, x, fx
            conv = (np.abs(fx) <= tl) | (hi - lo <= 4e-16)
            np.copyto(u_done, x, where=conv & ~closed)
            closed |= conv
            n_open = closed.size - np.count_nonzero(closed)
            if n_open == 0:
                u_out[pos] = u_done
                break
            if n_open < 0.8 * closed.size:  # shrink the working set to the open points
                u_out[pos] = u_done
                keep = np.flatnonzero(~closed)
                pos, cc, tgt, tl = pos[keep], cc.take(keep), tgt[keep], tl[keep]
                lo, hi, f_lo, f_hi = lo[keep], hi[keep], f_lo[keep], f_hi[keep]
                xp, fp, xc, fc = xp[keep], fp[keep], xc[keep], fc[keep]
                u_done, closed = u_done[keep], closed[keep]
        else:  # pragma: no cover - the bracket closes within a few tens of steps
            raise RuntimeError("generator slip solve did not converge")
        return u_out, feasible

    def _point(self, c: _Circuit, u: np.ndarray, feasible: np.ndarray, shape) -> GeneratorPoint:
        one_u, d2, y2, w_re, w2 = _terms(c, u, self._g_c)
        v0sq = c.v0 * c.v0
        i1_sq = v0sq / w2
        e1_sq = i1_sq * one_u * one_u / y2
        i2_sq = i1_sq * u * u / (y2 * d2)
        speed = 2.0 * np.pi * c.f0 / self.pole_pairs
        p_elec = -3.0 * v0sq * one_u * w_re / w2
        p_conv = 3.0 * v0sq * c.r2 * u / (w2 * y2 * d2)
        p_fric = self.c_fric * speed * speed
        p_mech = p_conv + p_fric
        p_scl = 3.0 * c.r1 * i1_sq
        p_rcl = 3.0 * c.r2 * i2_sq
        p_iron = 3.0 * e1_sq * self._g_c
        p_loss = p_scl + p_rcl + p_iron + p_fric
        eff = np.divide(p_elec, p_mech, out=np.zeros_like(p_mech), where=p_mech > 0.0)
        fields = {
            "speed_rad_s": speed,
            "torque_nm": p_mech / speed,
            "slip": -u / one_u,
            "frequency_hz": c.f0 * one_u,
            "v_phase_v": c.v0 * one_u,
            "i1_a": np.sqrt(i1_sq),
            "i2_a": np.sqrt(i2_sq),
            "p_mech_w": p_mech,
            "p_elec_w": p_elec,
            "p_scl_w": p_scl,
            "p_rcl_w": p_rcl,
            "p_iron_w": p_iron,
            "p_fric_w": p_fric,
            "p_loss_w": p_loss,
            "efficiency": eff,
            "feasible": feasible,
        }
        return GeneratorPoint(**{k: v.reshape(shape) for k, v in fields.items()})

    # ------------------------------------------------------------------ solves
    def at_electrical_power(self, speed_rad_s, p_elec_w, temp_k) -> GeneratorPoint:
        """The point delivering electrical power ``p_elec_w`` (>= 0) at a shaft speed.

        At ``p_elec_w = 0`` the shaft still supplies the losses. Points beyond the
        breakdown power at that speed and temperature are marked infeasible. The rated
        power is not applied here.

        Args:
            speed_rad_s: shaft speed, rad/s, > 0.
            p_elec_w: electrical power out, W, >= 0.
            temp_k: winding temperature, K.
        """
        speed = _positive("speed_rad_s", speed_rad_s)
        p = _non_negative("p_elec_w", p_elec_w)
        temp = _positive("temp_k", temp_k)
        shape = np.broadcast_shapes(speed.shape, p.shape, temp.shape)
        target = np.ravel(np.broadcast_to(p, shape))
        c, *knots = self._prepare(speed, temp, shape, _p_elec)
        u, feasible = self._solve_u(c, target, knots, _p_elec)
        return self._point(c, u, feasible, shape)

    def at_shaft_torque(self, speed_rad_s, torque_nm, temp_k) -> GeneratorPoint:
        """The point with shaft torque ``torque_nm`` (>= 0, into the generator) at a speed.

        The generator branch starts at s = 0, where the shaft torque equals the friction
        torque c_fric·ω; a smaller torque would need motoring (s > 0) and is marked
        infeasible (zero-slip placeholder), as are torques beyond the breakdown torque.

        Args:
            speed_rad_s: shaft speed, rad/s, > 0.
            torque_nm: shaft torque, N m, >= 0.
            temp_k: winding temperature, K.
        """
        speed = _positive("speed_rad_s", speed_rad_s)
        tau = _non_negative("torque_nm", torque_nm)
        temp = _positive("temp_k", temp_k)
        shape = np.broadcast_shapes(speed.shape, tau.shape, temp.shape)
        w = np.ravel(np.broadcast_to(speed, shape))
        target = np.ravel(np.broadcast_to(tau, shape)) * w - self.c_fric * w * w
        motoring = target < 0.0
        c, *knots = self._prepare(speed, temp, shape, _p_conv)
        u, feasible = self._solve_u(c, np.maximum(target, 0.0), knots, _p_conv)
        u = np.where(motoring, 0.0, u)
        return self._point(c, u, feasible & ~motoring, shape)

    def max_electrical_power_w(self, speed_rad_s, temp_k) -> np.ndarray:
        """Breakdown electrical power at a shaft speed and temperature, W."""
        speed = _positive("speed_rad_s", speed_rad_s)
        temp = _positive("temp_k", temp_k)
        shape = np.broadcast_shapes(speed.shape, temp.shape)
        return self._branch(self._circuit(speed, temp), _p_elec)[1][-1].reshape(shape)

    def max_shaft_torque_nm(self, speed_rad_s, temp_k) -> np.ndarray:
        """Breakdown shaft torque (converted plus friction) at a speed and temperature, N m."""
        speed = _positive("speed_rad_s", speed_rad_s)
        temp = _positive("temp_k", temp_k)
        shape = np.broadcast_shapes(speed.shape, temp.shape)
        p_conv = self._branch(self._circuit(speed, temp), _p_conv)[1][-1].reshape(shape)
        w = np.broadcast_to(speed, shape)
        return p_conv / w + self.c_fric * w

    # ------------------------------------------------------------------ thermal
    def heat_flow_w(self, temp_k) -> np.ndarray:
        """Heat received from the surroundings, Q = h·(T0 − T) (Eq. 10), W."""
        t = _positive("temp_k", temp_k)
        return self.h * (self.t0_k - t)

    def temperature_rate_k_per_s(self, temp_k, p_loss_w) -> np.ndarray:
        """dT/dt = (h·(T0 − T) + P_loss)/C (Eq. 10), K/s."""
        q = self.heat_flow_w(temp_k)
        p = _finite("p_loss_w", p_loss_w)
        return (q + p) / self.c_th

    def steady_temperature_k(self, p_loss_w) -> np.ndarray:
        """Temperature at which the losses all leave as heat, T0 + P_loss/h, K."""
        p = _non_negative("p_loss_w", p_loss_w)
        return self.t0_k + p / self.h

    # ------------------------------------------------------------------ exergy
    def exergy(self, point: GeneratorPoint, temp_k) -> dict[str, np.ndarray]:
        """Exergy rates of the generator at ``point`` and winding temperature ``temp_k``, W.

        Keys: ``x_shaft_w`` (+P_mech, shaft work entering), ``x_work_w`` (−P_elec,
        electrical work leaving), ``x_heat_w`` = (1 − T0/T)·h·(T0 − T), ``x_dest_w`` =
        −T0·P_loss/T (iron loss included, see the module docstring), ``x_stored_w`` =
        (1 − T0/T)·C·dT/dt. Balance: x_shaft + x_work + x_heat + x_dest − x_stored = 0.
        """
        t = _positive("temp_k", temp_k)
        carnot = 1.0 - self.t0_k / t
        q = self.h * (self.t0_k - t)
        p_loss = np.asarray(point.p_loss_w)
        terms = {
            "x_shaft_w": np.asarray(point.p_mech_w),
            "x_work_w": -np.asarray(point.p_elec_w),
            "x_heat_w": carnot * q,
            "x_dest_w": -self.t0_k * p_loss / t,
            "x_stored_w": carnot * (q + p_loss),
        }
        shape = np.broadcast_shapes(*(v.shape for v in terms.values()))
        return {k: np.broadcast_to(v, shape).copy() for k, v in terms.items()}
