"""The engine's cylinder as a single-zone first-law cycle (reading ``engine.cycle_model:
first_law``; docs/modelling.md §6.11).

The other in-cylinder model (:mod:`.engine_cycle`, the reading of ``m_atv-seiliger``) is
an air-standard Seiliger trace that neither loses its Woschni wall heat nor delivers the
Willans work. This module integrates the cycle that does, the default engine's: the first
law of the trapped gas over crank angle,

    dU = h_f dn_f - p dV - dQ_w,

from the intake valve's closing at BDC to the exhaust valve's opening at BDC, with

- the gas the engine's species (:mod:`.thermo`, absolute enthalpies, formation included),
  its composition moving from the trapped charge to the lean products as the fuel burns;
  the fuel enters at T0 with the enthalpy that reproduces the configured LHV, so the heat
  release is the chemistry's, not a prescribed rate;
- the burned fraction a Wiebe function, x_b = (1 - exp(-a u^(m+1)))/(1 - exp(-a)),
  u = (theta - theta_s)/Delta theta in [0, 1], a = 6.908 (99.9 % at the end of the burn,
  normalized to 1), m = 2 (Heywood, *Internal Combustion Engine Fundamentals*, §9.2.1);
- the wall heat Woschni's, as the trace's (:mod:`.engine_cycle`: its constants, the
  engine's ``woschni_scale`` and ``wall_temp_k``), now taken from the gas;
- the charge the engine's fresh air n_tr (its air path) mixed at constant pressure with
  a residual: the products left in the clearance volume at the exhaust pressure and at
  the isentropic blow-down temperature of the previous cycle's end state (a fixed point,
  iterated). The gas exchange takes place at one pressure, the charge's at IVC, so the
  piston does no net pumping work (the FMEP carries it) and the intake's throttling from
  p_im is irreversible but adiabatic.

Each crank step books exactly the work and heat it uses (trapezoidal p dV and q dt) and
solves the temperature from the new internal energy, so the exhaust that leaves (blow-down,
then displacement at the exchange pressure) less the fresh charge is n_f LHV - W_i - Q_w:
the engine's first-law residual when W_i is P_eng + P_fric.

:class:`FirstLawMap` phases the cycle at every point of a (speed, load) grid: the start of
the burn is solved so that W_i = P_eng + P_fric with the base fuel (the Willans line's, or
its light-load lift of §6.12, which only retards the burn further); where no start
delivers that much (the cycle's best is less: at low speed, where the Willans line is an
extrapolation, §6.5), the burn keeps its best start and the fuel is raised until it does.
The engine (:mod:`.engine`) reads the wall heat's share of the fuel and T_cyl, P_cyl from
bicubic splines over that grid, and the fuel factor from a bilinear one. The phasing takes
tens of seconds, so :func:`first_law_map` keeps its nodes in memory and on disk (under
``$EXMS_CACHE_DIR``, keyed by the engine's configuration and this code's digest): a
process phases an engine only once, and only the first process on a machine phases it.

Parameters (``engine`` section): ``cycle_model``, ``burn_duration_deg`` (Delta theta),
with the geometry, ``woschni_scale`` and ``wall_temp_k`` of the trace.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from exms_gym.cache import CacheDamaged, atomic_write, cache_dir, load_or_none
from exms_gym.components import thermo
from exms_gym.components.engine_cycle import WOSCHNI_C, WOSCHNI_SPEED_FACTOR
from exms_gym.components.thermo import CO2, H2O, O2, R_GAS
from exms_gym.digest import digest, files_digest

__all__ = ["FirstLawMap", "CycleRun", "burned_fraction", "first_law_map", "run_cycle"]

FloatArray = NDArray[np.float64]
WIEBE_A = 6.908  # 99.9 % burned at the end of the burn (Heywood §9.2.1)
WIEBE_M = 2.0
MOTORED_EXPONENT = 1.35  # Woschni's motored pressure, as the trace's compression
#: the crank grid (BDC to BDC) and the residual's fixed-point passes
N_CRANK, PASSES = 720, 3


@dataclass(frozen=True)
class CycleRun:
    """One cylinder's closed cycle at flat points; engine totals per second in W.

    ``w_ind_w`` gross indicated work, ``q_wall_w`` net wall heat (> 0 leaving the gas),
    ``t_cyl_k`` and ``p_cyl_pa`` the entropic means over the outgoing heat (Table 1's
    T_cyl, P_cyl as :mod:`.engine_cycle` defines them; NaN where no heat leaves),
    ``t_peak_k`` the peak gas temperature; per cycle: ``t_ivc_k``, ``p_ivc_pa`` (also the
    exhaust pressure), ``n_ivc`` the trapped moles (points x species), ``t_end_k``,
    ``p_end_pa``, ``n_end`` at BDC after expansion; the residual: ``n_residual`` moles (of
    the products' composition) at ``t_residual_k``, the temperature its last pass mixed
    in, and ``t_blowdown_k``, the one the end state gives (the fixed point's two sides);
    ``per_s`` cylinder cycles per second, engine total.
    """

    w_ind_w: FloatArray
    q_wall_w: FloatArray
    t_cyl_k: FloatArray
    p_cyl_pa: FloatArray
    t_peak_k: FloatArray
    t_ivc_k: FloatArray
    p_ivc_pa: FloatArray
    n_ivc: FloatArray
    t_end_k: FloatArray
    p_end_pa: FloatArray
    n_end: FloatArray
    n_residual: FloatArray
    t_residual_k: FloatArray
    t_blowdown_k: FloatArray
    per_s: FloatArray

    @property
    def residual_fraction(self) -> FloatArray:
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
        if np.max(np.abs(step), initial=0.0) < 1e-8:
            return t
    raise RuntimeError("isentropic blow-down temperature did not converge")


def burned_fraction(theta, start, duration):
    """Normalized Wiebe x_b at crank angles ``theta`` (rad) for per-point start, duration."""
    u = np.clip((theta[None, :] - start[:, None]) / duration[:, None], 0.0, 1.0)
    return (1.0 - np.exp(-WIEBE_A * u ** (WIEBE_M + 1.0))) / (1.0 - np.exp(-WIEBE_A))


def run_cycle(engine, w, p_fuel_w, start_deg, burn_deg, *, woschni_scale=None,
              wall_temp_k=None, n_crank=N_CRANK, passes=PASSES) -> CycleRun:  # fmt: skip
    """The cycle of ``engine`` (a :class:`.engine.DieselEngine`) at speeds ``w`` (rad/s)
    and fuel powers ``p_fuel_w`` (flat arrays), the burn starting ``start_deg`` after TDC
    and lasting ``burn_deg`` (scalars or arrays); ``woschni_scale`` and ``wall_temp_k``
    default to the engine's."""
    c, fuel = engine.cfg, engine.fuel
    w = np.asarray(w, float)
    p_fuel = np.broadcast_to(np.asarray(p_fuel_w, float), w.shape)
    start = np.broadcast_to(np.radians(start_deg), w.shape).astype(float)
    duration = np.broadcast_to(np.radians(burn_deg), w.shape).astype(float)
    k_w = c.woschni_scale if woschni_scale is None else woschni_scale
    t_w = c.wall_temp_k if wall_temp_k is None else wall_temp_k

    theta = np.linspace(-np.pi, np.pi, n_crank + 1)
    vol = engine.cycle.cylinder_volume_m3(theta)
    area = np.pi * c.bore_m**2 / 2.0 + 4.0 * vol / c.bore_m
    v_c, v_max = float(vol.min()), float(vol[0])
    v_d1 = v_max - v_c

    p_im, t_im, n_air = engine.air_path(w, p_fuel)
    per_s = c.n_cylinders * w / (4.0 * np.pi)
    n_tr = n_air / per_s
    n_f = p_fuel / c.lhv_j_per_kg / fuel.molar_mass_kg_per_mol / per_s
    f_air = engine.env.mole_fractions
    f_exh = engine.exhaust_mole_fractions(n_tr * f_air[O2] / (n_f * fuel.o2_per_fuel))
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
            done = np.max(np.abs(p_new / p_ivc - 1.0), initial=0.0) < 1e-13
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

        t, n = t_ivc.copy(), n0
        u = _u_total(t, n)
        p, q = wall(0, t, n)
        work, heat, q_out, s_out, ps_out = (np.zeros(w.shape) for _ in range(5))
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
            t_mid = 0.5 * (t + t_new)
            q_out += out
            s_out += out / t_mid
            ps_out += out * 0.5 * (p + p_pred) / t_mid
            t, n = t_new, n_next
            t_peak = np.maximum(t_peak, t)
            p, q = wall(i + 1, t, n)
        # the residual of the next cycle: the end state blown down isentropically
        f_end = n / n.sum(axis=-1, keepdims=True)
        s_end = thermo.mixture_entropy_molar(t, p, f_end)
        t_mixed, t_res = t_res, _t_of_s(s_end, p_ivc, f_end, t)

    some = s_out > 0.0
    safe = np.where(some, s_out, 1.0)
    return CycleRun(
        w_ind_w=work * per_s, q_wall_w=heat * per_s,
        t_cyl_k=np.where(some, q_out / safe, np.nan),
        p_cyl_pa=np.where(some, ps_out / safe, np.nan), t_peak_k=t_peak,
        t_ivc_k=t_ivc, p_ivc_pa=p_ivc, n_ivc=n0, t_end_k=t, p_end_pa=p, n_end=n,
        n_residual=n_res, t_residual_k=t_mixed, t_blowdown_k=t_res, per_s=per_s,
    )  # fmt: skip


#: the phasing grid: speeds every 50 rpm, 17 loads (tau / tau_full-load; with the light-load
#: lift, four cells below its fade instead of the uniform ones there), burn starts
N_LOADS = 17
SPEED_STEP_RPM = 50.0
STARTS_DEG = np.arange(-30.0, 47.5, 2.5)
_WORK_RTOL = 1e-5


class FirstLawMap:
    """The phased first-law cycle over (speed, load) and its splines.

    ``fuel_factor`` (>= 1: the fuel over the engine's base fuel, the Willans line's or its
    light-load lift, ``base_fuel_power_w``), ``wall_share`` (Q_w over the fuel), ``t_cyl_k``,
    ``p_cyl_pa`` at the grid's nodes; :meth:`lookup` interpolates.
    """

    #: the arrays that define a phased map (the cache's content)
    NODES = ("speed_rad_s", "load", "start_deg", "fuel_factor", "wall_share", "t_cyl_k",
             "p_cyl_pa")  # fmt: skip

    def __init__(self, engine, nodes: Mapping[str, FloatArray] | None = None):
        """Phase the cycle over ``engine``'s grid, or take the ``nodes`` of an earlier
        phasing of the same engine (:meth:`from_file`)."""
        from scipy.interpolate import RectBivariateSpline

        self.burn_deg = float(engine.cfg.burn_duration_deg)
        arrays = self._phased(engine) if nodes is None else nodes
        self.speed_rad_s, self.load = arrays["speed_rad_s"], arrays["load"]
        self.start_deg, self.fuel_factor = arrays["start_deg"], arrays["fuel_factor"]
        self.wall_share, self.t_cyl_k = arrays["wall_share"], arrays["t_cyl_k"]
        self.p_cyl_pa = arrays["p_cyl_pa"]
        # bicubic, but the fuel factor bilinear: it has a kink where it leaves 1, and a
        # cubic would ring there, raising the fuel where the cycle delivers the Willans work
        self._splines = {
            name: RectBivariateSpline(
                self.speed_rad_s, self.load, getattr(self, name), kx=k, ky=k, s=0
            )  # fmt: skip
            for name, k in (("fuel_factor", 1), ("wall_share", 3), ("t_cyl_k", 3), ("p_cyl_pa", 3))
        }
        self._engine = engine

    @staticmethod
    def grid(engine) -> tuple[FloatArray, FloatArray]:
        """The phasing grid's speeds (rad/s, every ``SPEED_STEP_RPM``) and loads."""
        c = engine.cfg
        n_speed = int(round((c.speed_max_rpm - c.speed_min_rpm) / SPEED_STEP_RPM)) + 1
        speed = np.linspace(engine.speed_min_rad_s, engine.speed_max_rad_s, n_speed)
        load = np.linspace(0.0, 1.0, N_LOADS)
        if c.light_load_fade is not None:
            # the light-load lift's fade (§6.12) resolved by four cells of its own, the
            # uniform nodes above it (those within a quarter step of it left out)
            fade = float(c.light_load_fade)
            above = load[load > fade + 0.25 / (N_LOADS - 1)]
            load = np.concatenate([fade * np.linspace(0.0, 1.0, 5), above])
        return speed, load

    def _phased(self, engine) -> dict[str, FloatArray]:
        speed, load = self.grid(engine)
        w = np.repeat(speed, load.size)
        tau = np.tile(load, speed.size) * engine.full_load_torque_nm(w)
        start, factor = self._phase(engine, w, tau)
        base = engine.base_fuel_power_w(w, tau)
        run = run_cycle(engine, w, base * factor, start, self.burn_deg)
        target = w * tau + engine.friction_power_w(w)
        off = np.abs(run.w_ind_w / target - 1.0)
        if np.max(off) > 10 * _WORK_RTOL:
            raise RuntimeError(f"the first-law cycle's phasing missed the Willans work by "
                               f"{100 * np.max(off):.3f} %")  # fmt: skip
        if np.any(run.q_wall_w <= 0.0):
            raise RuntimeError("the wall heat must leave the gas (Q_cyl > 0) at every point")
        shape = (speed.size, load.size)
        return {"speed_rad_s": speed, "load": load, "start_deg": start.reshape(shape),
                "fuel_factor": factor.reshape(shape),
                "wall_share": (run.q_wall_w / (base * factor)).reshape(shape),
                "t_cyl_k": run.t_cyl_k.reshape(shape), "p_cyl_pa": run.p_cyl_pa.reshape(shape)}  # fmt: skip

    def save(self, path: str | Path) -> Path:
        """Write the nodes to ``path`` (``.npz``, atomically)."""
        arrays = {name: getattr(self, name) for name in self.NODES}
        return atomic_write(path, lambda tmp: np.savez(tmp, **arrays))

    @classmethod
    def from_file(cls, engine, path: str | Path) -> FirstLawMap:
        """The map saved at ``path`` for ``engine``; :class:`~exms_gym.cache.CacheDamaged`
        if its nodes are not of ``engine``'s grid or not finite."""
        with np.load(path) as f:
            nodes = {name: np.asarray(f[name], dtype=float) for name in cls.NODES}
        speed, load = cls.grid(engine)
        if not (np.array_equal(nodes["speed_rad_s"], speed)
                and np.array_equal(nodes["load"], load)):  # fmt: skip
            raise CacheDamaged("its grid is not the engine's")
        for name in cls.NODES[2:]:
            if nodes[name].shape != (speed.size, load.size) or not np.isfinite(nodes[name]).all():
                raise CacheDamaged(f"{name} is not a finite {speed.size} x {load.size} array")
        return cls(engine, nodes)

    def _phase(self, engine, w, tau) -> tuple[FloatArray, FloatArray]:
        """Per point: the start of the burn and the fuel factor that deliver P_eng + P_fric
        (the retarded root with the base fuel; else its best start, more fuel)."""
        target = w * tau + engine.friction_power_w(w)
        base = engine.base_fuel_power_w(w, tau)
        n, k = w.size, STARTS_DEG.size
        scan = run_cycle(engine, np.repeat(w, k), np.repeat(base, k), np.tile(STARTS_DEG, n),
                         self.burn_deg).w_ind_w.reshape(n, k) / target[:, None]  # fmt: skip
        top = np.argmax(scan, axis=1)
        reach = scan[np.arange(n), top] >= 1.0
        if np.any(reach & (scan[:, -1] >= 1.0)):
            raise RuntimeError("the burn cannot be retarded enough within the starts searched")
        # reachable: bracket the root on the retarded side, then regula falsi
        after = np.where(np.arange(k)[None, :] > top[:, None], scan, np.inf)
        hi = np.argmax(after < 1.0, axis=1)
        lo_s, hi_s = STARTS_DEG[np.maximum(hi - 1, 0)], STARTS_DEG[hi]
        lo_f = scan[np.arange(n), np.maximum(hi - 1, 0)] - 1.0
        hi_f = scan[np.arange(n), hi] - 1.0
        # unreachable: the best start (a parabola through the scan's top three), more fuel
        i = np.clip(top, 1, k - 2)
        y0, y1, y2 = (scan[np.arange(n), i + d] for d in (-1, 0, 1))
        curv = y0 - 2.0 * y1 + y2
        shift = np.where(curv < 0.0, 0.5 * (y0 - y2) / np.where(curv < 0.0, curv, -1.0), 0.0)
        best = STARTS_DEG[i] + np.clip(shift, -1.0, 1.0) * (STARTS_DEG[1] - STARTS_DEG[0])
        start = np.where(reach, lo_s - lo_f * (hi_s - lo_s) / (hi_f - lo_f), best)
        f_old, r_old = np.ones(n), scan[np.arange(n), top]
        factor = np.where(reach, 1.0, 1.0 / np.maximum(r_old, 1e-3))
        for _ in range(12):
            ratio = run_cycle(engine, w, base * factor, start, self.burn_deg).w_ind_w / target
            err = ratio - 1.0
            if np.max(np.abs(err)) < _WORK_RTOL:
                break
            # reachable: keep the bracket and interpolate; unreachable: a secant on the fuel
            left = reach & (err > 0.0)
            lo_s, lo_f = np.where(left, start, lo_s), np.where(left, err, lo_f)
            right = reach & (err <= 0.0)
            hi_s, hi_f = np.where(right, start, hi_s), np.where(right, err, hi_f)
            start = np.where(reach, lo_s - lo_f * (hi_s - lo_s) / (hi_f - lo_f), start)
            slope = (ratio - r_old) / np.where(factor != f_old, factor - f_old, 1.0)
            step = np.where(slope > 0.0, -err / np.where(slope > 0.0, slope, 1.0), 0.0)
            f_old, r_old = factor, ratio
            factor = np.where(reach, 1.0, np.where(slope > 0.0, factor + step, factor / ratio))
        return start, factor

    def lookup(self, w: FloatArray, tau: FloatArray) -> dict[str, FloatArray]:
        """Fuel factor, wall-heat share, T_cyl (K) and P_cyl (Pa) at flat points."""
        load = tau / np.maximum(self._engine.full_load_torque_nm(w), 1e-9)
        w = np.clip(w, self.speed_rad_s[0], self.speed_rad_s[-1])
        load = np.clip(load, 0.0, 1.0)
        out = {name: s.ev(w, load) for name, s in self._splines.items()}
        out["fuel_factor"] = np.maximum(out["fuel_factor"], 1.0)
        return out


_MEMORY: dict[str, FirstLawMap] = {}
#: the code a phased map depends on, files of this folder: the cycle, the engine's air path
#: and gas, the trace's Woschni constants (a change to any of them is another map); the
#: genset maps' model version (:func:`exms_gym.maps.model_version`) counts them too
CYCLE_SOURCES = ("thermo.py", "engine.py", "engine_cycle.py", "engine_first_law.py",
                 "published_no_load.py")  # fmt: skip


@cache
def _code_version() -> str:
    """The digest of :data:`CYCLE_SOURCES`, read once per process."""
    return files_digest((Path(__file__).resolve().parent / name for name in CYCLE_SOURCES), 12)


def cache_path(engine) -> Path:
    """Where :func:`first_law_map` keeps the phased map of ``engine``."""
    key = digest(engine.cfg.model_dump(mode="json"), engine.reference.model_dump(mode="json"))
    return cache_dir() / f"first_law_{key}_{_code_version()}.npz"


def first_law_map(engine) -> FirstLawMap:
    """The phased map of ``engine``: from memory, then the disk cache, else phased (tens of
    seconds) and cached; a damaged cache file is phased again and replaced."""
    path = cache_path(engine)
    key = str(path)
    if key not in _MEMORY:
        fl = load_or_none(path, lambda p: FirstLawMap.from_file(engine, p), "first-law cycle cache")
        if fl is None:
            fl = FirstLawMap(engine)
            fl.save(path)
        _MEMORY[key] = fl
    return _MEMORY[key]
