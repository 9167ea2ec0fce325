"""A single-zone first-law cycle of one cylinder of the engine (for the tests).

The engine model's in-cylinder trace (:mod:`exms_gym.components.engine_cycle`) is an
air-standard Seiliger cycle that neither loses its Woschni wall heat nor delivers the
Willans work (docs/modelling.md §6.11). This module integrates the cycle that would: the
first law of the trapped gas over crank angle,

    dU = h_f dn_f - p dV - dQ_w,

from the intake valve's closing at BDC to the exhaust valve's opening at BDC, with

- the gas the engine's species (:mod:`exms_gym.components.thermo`, absolute enthalpies,
  formation included), its composition moving from the trapped charge to the lean
  products as the fuel burns; the fuel enters at T0 with the enthalpy that reproduces
  the configured LHV, so the heat release is the chemistry's, not a prescribed rate;
- the burned fraction a Wiebe function, x_b = (1 - exp(-a u^(m+1)))/(1 - exp(-a)),
  u = (theta - theta_s)/Delta theta in [0, 1], with a = 6.908 (99.9 % at the end of
  the burn, normalized to 1) and m = 2 (Heywood, *Internal Combustion Engine
  Fundamentals*, §9.2.1); the start theta_s and duration Delta theta are arguments;
- the wall heat Woschni's, as the engine's (same constants, scale and wall temperature
  unless given), now taken from the gas;
- the charge the engine's fresh air n_tr (its air path) mixed at constant pressure with
  a residual: the products left in the clearance volume at the exhaust pressure and at
  the isentropic blow-down temperature of the previous cycle's end state (a fixed point,
  iterated). The gas exchange takes place at one pressure, the charge's pressure at IVC,
  so the piston does no net pumping work and the intake's throttling from p_im is
  irreversible but adiabatic.

Energy is conserved by construction of the step: each crank step books exactly the work
and heat it uses (trapezoidal p dV and q dt), and the temperature is solved from the new
internal energy. The exhaust enthalpy that then leaves (blow-down, then displacement at
the exchange pressure) less the fresh charge's is n_f LHV - W_i - Q_w per cycle, which is
the engine's first-law residual when W_i is its Willans work P_eng + P_fric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exms_gym.components import thermo
from exms_gym.components.engine_cycle import WOSCHNI_C, WOSCHNI_SPEED_FACTOR
from exms_gym.components.thermo import CO2, H2O, O2, R_GAS

WIEBE_A = 6.908  # 99.9 % burned at the end of the burn (Heywood §9.2.1)
WIEBE_M = 2.0
MOTORED_EXPONENT = 1.35  # Woschni's motored pressure, as the engine's compression


@dataclass(frozen=True)
class FirstLawCycle:
    """One cylinder's closed cycle at flat points; engine totals per second in W.

    ``w_ind_w`` gross indicated work, ``q_wall_w`` net wall heat (> 0 leaving the gas),
    ``t_cyl_k`` the entropic mean temperature of the outgoing heat (the engine's T_cyl
    definition; NaN where no heat leaves), ``t_peak_k`` the peak gas temperature; per cycle: ``t_ivc_k``,
    ``p_ivc_pa`` (also the exhaust pressure), ``n_ivc`` the trapped moles (points x
    species), ``t_end_k``, ``p_end_pa``, ``n_end`` at BDC after expansion; the residual:
    ``n_residual`` moles (of the products' composition) at ``t_residual_k``, the
    temperature its last pass mixed in, and ``t_blowdown_k``, the one the end state
    gives (the fixed point's two sides); ``per_s`` cylinder cycles per second.
    """

    w_ind_w: np.ndarray
    q_wall_w: np.ndarray
    t_cyl_k: np.ndarray
    t_peak_k: np.ndarray
    t_ivc_k: np.ndarray
    p_ivc_pa: np.ndarray
    n_ivc: np.ndarray
    t_end_k: np.ndarray
    p_end_pa: np.ndarray
    n_end: np.ndarray
    n_residual: np.ndarray
    t_residual_k: np.ndarray
    t_blowdown_k: np.ndarray
    per_s: np.ndarray

    @property
    def residual_fraction(self) -> np.ndarray:
        return self.n_residual / self.n_ivc.sum(axis=-1)


def _u_total(t, n):
    """Internal energy (J) of moles ``n`` (points x species) at T."""
    nt = n.sum(axis=-1)
    return nt * (thermo.mixture_enthalpy_molar(t, n / nt[:, None]) - R_GAS * t)


def _t_of_u(u_total, n, guess):
    nt = n.sum(axis=-1)
    return thermo.solve_temperature(
        u_total / nt, n / nt[:, None], guess, constant_volume=True, tol_k=1e-8
    )


def _t_of_s(s_molar, p_pa, f, guess):
    """Temperature at which the mixture f at p has molar entropy s (Newton, ds/dT = cp/T)."""
    t = np.array(guess, dtype=float)
    for _ in range(50):
        step = (thermo.mixture_entropy_molar(t, p_pa, f) - s_molar) * t
        step /= thermo.mixture_cp_molar(t, f)
        t = np.clip(t - step, thermo.T_MIN_K, thermo.T_MAX_K)
        if np.max(np.abs(step)) < 1e-8:
            return t
    raise RuntimeError("isentropic blow-down temperature did not converge")


def burned_fraction(theta, start, duration):
    """Normalized Wiebe x_b at crank angles ``theta`` (rad) for per-point start, duration."""
    u = np.clip((theta[None, :] - start[:, None]) / duration[:, None], 0.0, 1.0)
    return (1.0 - np.exp(-WIEBE_A * u ** (WIEBE_M + 1.0))) / (1.0 - np.exp(-WIEBE_A))


def run(engine, w, p_fuel_w, start_deg, burn_deg, *, woschni_scale=None, wall_temp_k=None,
        n_crank=720, passes=3) -> FirstLawCycle:  # fmt: skip
    """The cycle at speeds ``w`` (rad/s) and fuel powers ``p_fuel_w`` (flat arrays), the
    burn starting at ``start_deg`` after TDC and lasting ``burn_deg`` (scalars or arrays);
    ``passes`` iterations of the residual's temperature."""
    c, fuel = engine.cfg, engine.fuel
    w = np.asarray(w, float)
    p_fuel = np.broadcast_to(np.asarray(p_fuel_w, float), w.shape)
    start = np.broadcast_to(np.radians(start_deg), w.shape).astype(float)
    duration = np.broadcast_to(np.radians(burn_deg), w.shape).astype(float)
    k_w = c.woschni_scale if woschni_scale is None else woschni_scale
    t_w = c.wall_temp_k if wall_temp_k is None else wall_temp_k

    theta = np.linspace(-np.pi, np.pi, n_crank + 1)
    vol = engine.cylinder_volume_m3(theta)
    area = np.pi * c.bore_m**2 / 2.0 + 4.0 * vol / c.bore_m
    v_c, v_max = float(vol.min()), float(vol[0])
    v_d1 = v_max - v_c

    p_im, t_im, n_air = engine.air_path(w, p_fuel)
    cycle_s = 4.0 * np.pi / w  # one cylinder's cycle
    per_s = c.n_cylinders / cycle_s  # cylinder cycles per second, engine total
    n_tr = n_air / per_s
    n_f = p_fuel / c.lhv_j_per_kg / fuel.molar_mass_kg_per_mol / per_s
    f_air = engine.env.mole_fractions
    lam = n_tr * f_air[O2] / (n_f * fuel.o2_per_fuel)
    f_exh = engine.exhaust_mole_fractions(lam)
    change = np.zeros(5)
    change[CO2], change[H2O], change[O2] = fuel.x, fuel.y / 2.0, -fuel.o2_per_fuel
    h_f = fuel.enthalpy_t0_j_per_mol
    x_b = burned_fraction(theta, start, duration)
    s_p = c.stroke_m * w / np.pi
    coeff = k_w * WOSCHNI_C * c.bore_m**-0.2 * 1000.0**-0.8
    dt = (theta[1] - theta[0]) / w
    h_fresh = n_tr * thermo.mixture_enthalpy_molar(t_im, f_air)

    t_res = np.full(w.shape, 700.0)
    for _ in range(passes):
        # the charge: fresh air and residual products mixed at the exchange pressure
        h_res = thermo.mixture_enthalpy_molar(t_res, f_exh)
        p_ivc, t_ivc = p_im.copy(), t_im.copy()
        for _ in range(50):
            n_res = p_ivc * v_c / (R_GAS * t_res)
            n0 = n_tr[:, None] * f_air + n_res[:, None] * f_exh
            nt = n0.sum(axis=-1)
            t_ivc = thermo.solve_temperature(
                (h_fresh + n_res * h_res) / nt, n0 / nt[:, None], t_ivc
            )
            p_new = nt * R_GAS * t_ivc / v_max
            done = np.max(np.abs(p_new / p_ivc - 1.0)) < 1e-13
            p_ivc = p_new
            if done:
                break
        rho_ref = v_d1 * t_ivc / (p_ivc * v_max)

        def wall(i, t, n, p_ivc=p_ivc, rho_ref=rho_ref):
            p = n.sum(axis=-1) * R_GAS * t / vol[i]
            fired = 0.0
            if theta[i] > 0.0:
                fired = np.maximum(p - p_ivc * (v_max / vol[i]) ** MOTORED_EXPONENT, 0.0)
            speed = (
                WOSCHNI_SPEED_FACTOR * s_p + c.woschni_combustion_coeff_m_per_s_k * rho_ref * fired
            )
            h_c = coeff * p**0.8 * t**-0.55 * speed**0.8
            return p, h_c * area[i] * (t - t_w)

        t = t_ivc.copy()
        n = n0
        u = _u_total(t, n)
        p, q = wall(0, t, n)
        work = np.zeros(w.shape)
        heat = np.zeros(w.shape)
        q_out = np.zeros(w.shape)
        s_out = np.zeros(w.shape)
        t_peak = t.copy()
        for i in range(n_crank):
            n_next = n0 + (x_b[:, i + 1] * n_f)[:, None] * change
            released = h_f * n_f * (x_b[:, i + 1] - x_b[:, i])
            dv = vol[i + 1] - vol[i]
            t_pred = _t_of_u(u + released - p * dv - q * dt, n_next, t)
            p_pred, q_pred = wall(i + 1, t_pred, n_next)
            d_work = 0.5 * (p + p_pred) * dv
            d_heat = 0.5 * (q + q_pred) * dt
            u = u + released - d_work - d_heat
            t_new = _t_of_u(u, n_next, t_pred)
            work += d_work
            heat += d_heat
            out = np.maximum(d_heat, 0.0)
            q_out += out
            s_out += out / (0.5 * (t + t_new))
            t, n = t_new, n_next
            t_peak = np.maximum(t_peak, t)
            p, q = wall(i + 1, t, n)
        # the residual of the next cycle: the end state blown down isentropically
        f_end = n / n.sum(axis=-1, keepdims=True)
        s_end = thermo.mixture_entropy_molar(t, p, f_end)
        t_mixed, t_res = t_res, _t_of_s(s_end, p_ivc, f_end, t)

    t_cyl = np.where(s_out > 0.0, q_out / np.where(s_out > 0.0, s_out, 1.0), np.nan)
    return FirstLawCycle(
        w_ind_w=work * per_s, q_wall_w=heat * per_s, t_cyl_k=t_cyl, t_peak_k=t_peak,
        t_ivc_k=t_ivc, p_ivc_pa=p_ivc, n_ivc=n0, t_end_k=t, p_end_pa=p, n_end=n,
        n_residual=n_res, t_residual_k=t_mixed, t_blowdown_k=t_res, per_s=per_s,
    )  # fmt: skip
