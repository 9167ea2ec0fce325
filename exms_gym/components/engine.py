"""Diesel engine: a mean-value energy and exergy model of a 260 kW, 10 L heavy-duty six.

Paper §2.6 (Eq. 12, Table 1), Appendix C; docs/modelling.md §6. The paper's engine model (its
ref. [24], Pozzato, Rizzo, Onori 2021) has no public coefficients, so it is rebuilt here
from standard pieces, each listed below, and calibrated to a heavy-duty diesel. Every
quantity is a steady-state function of engine speed omega and brake torque tau,
vectorized over any broadcast shape (:meth:`DieselEngine.evaluate`).

Operating range. Speeds ``speed_min_rpm``..``speed_max_rpm``; brake torque from 0 to the
full-load curve (linear in the ``full_load_*`` table) capped at the rated power,
tau_fl(omega) = min(table, P_rated/omega). Outside the range a point is infeasible: its
``feasible`` flag is False, ``speed_rpm`` and ``torque_nm`` echo the request and every
other field holds the finite values of the nearest feasible point (speed clipped to the
range, torque to [0, tau_fl]), for which the balances below still close.

1. Friction and fuel (one mechanism, Table 1's FMEP and a Willans line):

    S_p    = 2 S omega/(2 pi)                          mean piston speed
    FMEP   = 1000 (C1 + C2 omega + C3 S_p^2)           Pa (C in kPa; Table 1)
    P_fric = FMEP V_d omega/(4 pi)                     friction and pumping power
    P_fuel = (P_eng + P_fric)/e(omega) = LHV m_f       Willans line, P_0 = P_fric

with e(omega) linear in the ``willans_*`` table (held constant outside it); the optional
light-load reading lifts it towards no load to a published map's no-load fuel (§6.12,
:mod:`.published_no_load`). C1..C3 are a non-negative least-squares fit to the Willans
intercepts of a 10 L, 261 kW map (P_0 = 7.0, 12.6, 16.1, 21.2 kW at 1200..2100 rpm,
docs/modelling.md §6), so the intercept and X_fric = -P_fric are the same friction.

2. Air path (no EGR, x_EGR = 0 in Table 1). Boost rises with the fuel per cycle, the
turbocharger's drive, normalised by its largest value on the full-load curve, L in [0, 1]:

    PR   = p_im/P0 = 1 + (PR_max - 1) L^k
    T_im = T0 + (T_im,fl - T0)(PR - 1)/(PR_max - 1)    after the intercooler
    n_air = eta_v p_im V_d/(R T_im) omega/(4 pi)      mol/s, humid reference air
    lambda = n_air f_O2 / (n_f (x + y/4))

The intake air is the reference environment's composition (humid, inert rest as AR).

3. In-cylinder state. With ``cycle_model: first_law`` (the default vehicle's,
docs/modelling.md §6.11) Q_cyl, the net wall heat (W, > 0 leaving the gas), T_cyl and
P_cyl come from the single-zone first-law cycle of :mod:`.engine_first_law`, phased over
the map to deliver P_eng + P_fric, and the fuel is the Willans line's times that cycle's
factor (> 1 where the line asks more work than the cycle gives). With the key left out
(the profiles m_atv-seiliger and m_atv-paper) they come from :mod:`.engine_cycle`: an
air-standard Seiliger cycle per operating point, resolved over the closed part of the
cycle on ``n_crank`` crank angles clustered at TDC, with Woschni's wall heat integrated
over it.

4. Mean in-cylinder temperature and pressure (Table 1's T_cyl, P_cyl, :mod:`.engine_cycle`):
the entropic means over the crank angles at which heat leaves the gas (T > T_w),

    T_cyl = Q_out / int_out(dQ/T),    P_cyl = int_out(p dQ/T) / int_out(dQ/T),

and X_heat = (1 - T0/T_cyl)(-Q_cyl) transfers the net wall heat at that temperature
(:mod:`.engine_cycle` says why the mean is taken over the outgoing heat only).

5. Exhaust: lean combustion C_xH_y + lambda (x + y/4)/f_O2 (air) -> products, per mole of
fuel nu_E = nu_I + (CO2: +x, H2O: +y/2, O2: -(x + y/4)); the first law sets the exhaust
enthalpy rise over the intake,

    h_exh = P_fuel - P_eng - Q_cyl - P_fric
          = n_E (h_E(T_exh) - h_E(T0)) - n_I (h_I(T_im) - h_I(T0))

and T_exh follows by a vectorized Newton solve on the exhaust mixture's enthalpy. Fuel
power = brake power + wall heat + friction heat + exhaust enthalpy rise, exactly.

6. Exergy terms, in the form of the paper's Table 1 (signs: in > 0, out and destroyed < 0):

    X_fuel   = phi LHV m_f                                      (Eq. 12, phi = 1.0616)
    X_intake = n_I sum f_I (psi_ch + psi_ph(T_im))               (>= 0; psi_ch = 0 here)
    X_work   = -P_eng
    X_heat   = (1 - T0/T_cyl)(-Q_cyl)
    X_exh    = -n_E sum f_E (psi_ch + psi_ph(T_exh))
    X_comb   = -(T0/T_cyl) n_f [ g_f - x g_CO2 - (y/2) g_H2O + (x + y/4) g_O2
               + lambda (x + y/4) (f_N2/f_O2) R T_cyl ln(f_N2,I/f_N2,E)        (+ AR alike)
               + R T_cyl sum_{O2,CO2,H2O} (nu_I ln(f_I P_cyl/P0) - nu_E ln(f_E P_cyl/P0)) ]
    X_fric   = -P_fric
    X_others = -(X_fuel + X_intake + X_work + X_heat + X_exh + X_comb + X_fric)

g at T_cyl (fuel: :class:`.thermo.Fuel`) and P0 read as the g's standard pressure
P° = 1 bar; the configured air's N2/O2 ratio replaces Table 1's 3.76. The bracket is the
Gibbs energy released by burning the fuel with the trapped air at (T_cyl, P_cyl), so
X_comb = -T0 S_gen of that reaction releasing its heat at T_cyl. X_others collects what
the pieces above leave unexplained: heat release and gas-to-gas mixing away from T_cyl,
the gas exchange, and the gap between the Willans fuel map and the ideal cycle.

Calibration (values in the ``engine`` config section; docs/modelling.md §6.10 tabulates the
targets and what each profile gives): ``woschni_scale`` and the effective wall temperature
T_w (570 K, TDC-weighted: piston crown and fire deck) set the wall heat and the exhaust at
rated power; PR_max = 2.6 with k = 1.5 give lambda 1.57..1.78 on the full-load curve. With
the first-law cycle the idle fuel is raised from the Willans line's 8.2 kW to the 10.4 kW
the cycle needs to deliver the friction. Peak brake efficiency 43.4 %.

Parameters (``engine`` section of the vehicle config; those of the cylinder geometry,
the Seiliger cycle and the wall heat are in :mod:`.engine_cycle`):

Parameter | Unit | Default | Source
--- | --- | --- | ---
``rated_power_w`` | W | 260,000 | Paper §2
``n_cylinders``, ``bore_m``, ``stroke_m`` | -, m, m | 6, 0.125, 0.136 | docs/modelling.md §6 (10.0 L six)
``speed_min_rpm``, ``speed_max_rpm`` | rpm | 800, 2100 | docs/modelling.md §6
``full_load_speed_rpm``, ``_torque_nm`` | rpm, N m | 6 points, 1,550 N m peak | docs/modelling.md §6
``willans_speed_rpm``, ``_efficiency`` (e) | rpm, - | 0.444..0.458 | docs/modelling.md §6 (261 kW map)
``fmep_c1_kpa``, ``_c2_kpa_s``, ``_c3_...`` (C1..C3) | kPa, s, s^2/m^2 | 11.84, 0.509, 0 | docs/modelling.md §6
``lhv_j_per_kg`` (LHV) | J/kg | 43.0e6 | docs/modelling.md §6
``fuel_carbon_atoms``, ``fuel_hydrogen_atoms`` (x, y) | - | 12, 23 | docs/modelling.md §6 (C12H23)
``volumetric_efficiency`` (eta_v) | - | 0.90 | docs/modelling.md §6 (turbocharged diesel)
``boost_pressure_ratio_max`` (PR_max) | - | 2.6 | calibrated: lambda on the full-load curve
``boost_load_exponent`` (k) | - | 1.5 | calibrated: lambda on the full-load curve
``intake_temp_full_load_k`` (T_im,fl) | K | 325 | docs/modelling.md §6 (intercooler outlet)
``cycle_model`` | - | first_law (absent: Seiliger, m_atv-seiliger) | docs/modelling.md §6.8, §6.11
``burn_duration_deg`` | deg | 40 (first_law only) | docs/modelling.md §6.11 (Wiebe, Heywood §9.2.1)
``light_load_fuel``, ``_fade`` | -, - | absent (vecto_6_9l, 0.05..0.09: a reading) | docs/modelling.md §6.12 (VECTO)
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exms_gym.checks import finite as _finite
from exms_gym.components import thermo
from exms_gym.components.engine_cycle import SeiligerCycle
from exms_gym.components.engine_first_law import FirstLawMap, first_law_map
from exms_gym.components.published_no_load import BY_KEY, LightLoadLift
from exms_gym.components.thermo import AR, CO2, H2O, N2, O2, R_GAS
from exms_gym.config import EngineConfig, ReferenceConfig

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

RPM_TO_RAD_S = 2.0 * np.pi / 60.0
_CHUNK = 8192
_RTOL = 1e-9


@dataclass(frozen=True)
class EnginePoint:
    """Engine operating point(s); every field is an array of the broadcast input shape.

    Powers and exergy rates in W (exergy signs as the paper's: in > 0, out and destroyed
    < 0), temperatures in K, ``p_cyl_bar`` in bar, ``fuel_g_s`` in g/s.
    """

    speed_rpm: FloatArray
    torque_nm: FloatArray
    p_eng_w: FloatArray
    fuel_g_s: FloatArray
    p_fuel_w: FloatArray
    p_fric_w: FloatArray
    q_cyl_w: FloatArray
    h_exh_w: FloatArray
    t_exh_k: FloatArray
    x_fuel_w: FloatArray
    x_intake_w: FloatArray
    x_work_w: FloatArray
    x_heat_w: FloatArray
    x_exh_w: FloatArray
    x_comb_w: FloatArray
    x_fric_w: FloatArray
    x_others_w: FloatArray
    t_cyl_k: FloatArray
    p_cyl_bar: FloatArray
    lambda_: FloatArray
    feasible: BoolArray

    @property
    def x_dest_w(self) -> FloatArray:
        """Engine exergy destruction X_comb + X_fric + X_others (<= 0)."""
        return self.x_comb_w + self.x_fric_w + self.x_others_w

    def energy_residual_w(self) -> FloatArray:
        """First law: P_fuel - P_eng - Q_cyl - P_fric - h_exh (zero to round-off)."""
        return self.p_fuel_w - self.p_eng_w - self.q_cyl_w - self.p_fric_w - self.h_exh_w

    def exergy_residual_w(self) -> FloatArray:
        """Sum of all exergy terms (zero to round-off, X_others closing it)."""
        return (
            self.x_fuel_w
            + self.x_intake_w
            + self.x_work_w
            + self.x_heat_w
            + self.x_exh_w
            + self.x_comb_w
            + self.x_fric_w
            + self.x_others_w
        )

    def as_dict(self) -> dict[str, FloatArray]:
        """The fields under their ``engine_map.csv`` column names (``lambda_`` -> ``lambda``)."""
        return {
            ("lambda" if f.name == "lambda_" else f.name): getattr(self, f.name)
            for f in fields(self)
        }

    def to_frame(self):  # -> pandas.DataFrame
        """A flat table, one row per point (C order), with the CSV column names."""
        import pandas as pd

        return pd.DataFrame({k: np.ravel(v) for k, v in self.as_dict().items()})


class DieselEngine:
    """The 260 kW diesel as a static map of (speed, torque); see the module docstring.

    Args:
        cfg: the ``engine`` section.
        reference: the ``reference`` section (T0, P0, reference environment).
        n_crank: crank angles resolving the closed cycle (clustered at TDC).

    Example:
        >>> from exms_gym.config import load_vehicle_config
        >>> cfg = load_vehicle_config()
        >>> engine = DieselEngine(cfg.engine, cfg.reference)
        >>> p = engine.evaluate(1800 * RPM_TO_RAD_S, 1000.0)
        >>> bool(p.feasible), round(float(p.p_eng_w) / 1e3, 1)
        (True, 188.5)
        >>> round(float(p.p_eng_w / p.p_fuel_w), 3)  # brake efficiency
        0.42
        >>> abs(float(p.exergy_residual_w())) < 1e-6
        True
    """

    def __init__(self, cfg: EngineConfig, reference: ReferenceConfig, n_crank: int = 72):
        if n_crank < 16:
            raise ValueError(f"n_crank must be at least 16, got {n_crank}")
        self.cfg = cfg
        self.reference = reference
        self.env = thermo.ReferenceEnvironment.from_config(reference)
        self.fuel = thermo.Fuel.from_config(cfg, self.env)
        self.t0_k = self.env.t0_k
        self.p0_pa = self.env.p0_pa
        self.speed_min_rad_s = cfg.speed_min_rpm * RPM_TO_RAD_S
        self.speed_max_rad_s = cfg.speed_max_rpm * RPM_TO_RAD_S
        self.max_power_w = cfg.rated_power_w
        self.displacement_m3 = cfg.displacement_m3
        self._fl_speed = np.asarray(cfg.full_load_speed_rpm) * RPM_TO_RAD_S
        self._fl_torque = np.asarray(cfg.full_load_torque_nm, dtype=np.float64)
        self._we_speed = np.asarray(cfg.willans_speed_rpm) * RPM_TO_RAD_S
        self._we_eff = np.asarray(cfg.willans_efficiency, dtype=np.float64)
        self.cycle = SeiligerCycle(cfg, n_crank)  # checks the slider-crank geometry
        self.light_load: LightLoadLift | None = None  # the Willans line's lift (§6.12)
        if cfg.light_load_fuel is not None and cfg.light_load_fade is not None:  # both or none
            self.light_load = LightLoadLift(self, BY_KEY[cfg.light_load_fuel], cfg.light_load_fade)

        # largest fuel energy per cycle on the full-load curve: the boost's full scale
        w = np.linspace(self.speed_min_rad_s, self.speed_max_rad_s, 401)
        q = self.base_fuel_power_w(w, self.full_load_torque_nm(w)) * 4.0 * np.pi / w
        self._q_cycle_max_j = float(q.max())
        # the first-law cycle's phasing over the map (docs/modelling.md §6.11), or None
        self.first_law: FirstLawMap | None = first_law_map(self) if cfg.first_law else None

    # ---- envelope -------------------------------------------------------------------
    @property
    def speed_range_rad_s(self) -> tuple[float, float]:
        return self.speed_min_rad_s, self.speed_max_rad_s

    def full_load_torque_nm(self, speed_rad_s: ArrayLike) -> FloatArray:
        """Full-load brake torque (N m): the table, capped at rated power; 0 off the range."""
        w = _finite("speed_rad_s", speed_rad_s)
        table = np.interp(w, self._fl_speed, self._fl_torque)
        cap = self.max_power_w / np.maximum(w, 1e-9)
        inside = (w >= self.speed_min_rad_s * (1 - _RTOL)) & (
            w <= self.speed_max_rad_s * (1 + _RTOL)
        )
        return np.where(inside, np.minimum(table, cap), 0.0)

    def is_feasible(self, speed_rad_s: ArrayLike, torque_nm: ArrayLike) -> BoolArray:
        """Speed within range, 0 <= torque <= full load, power <= rated."""
        w = _finite("speed_rad_s", speed_rad_s)
        tau = _finite("torque_nm", torque_nm)
        w, tau = np.broadcast_arrays(w, tau)
        inside = (w >= self.speed_min_rad_s * (1 - _RTOL)) & (
            w <= self.speed_max_rad_s * (1 + _RTOL)
        )
        tau_max = self.full_load_torque_nm(w)
        return (
            inside
            & (tau >= 0.0)
            & (tau <= tau_max * (1 + _RTOL))
            & (w * tau <= self.max_power_w * (1 + _RTOL))
        )

    # ---- friction and fuel ----------------------------------------------------------
    def fmep_pa(self, speed_rad_s: ArrayLike) -> FloatArray:
        """FMEP = 1000 (C1 + C2 omega + C3 S_p^2), Pa (Table 1)."""
        w = np.asarray(speed_rad_s, dtype=np.float64)
        c = self.cfg
        sp = self.cycle.piston_speed_m_s(w)  # S_p = 2 S n
        return 1000.0 * (c.fmep_c1_kpa + c.fmep_c2_kpa_s * w + c.fmep_c3_kpa_s2_per_m2 * sp**2)

    def friction_power_w(self, speed_rad_s: ArrayLike) -> FloatArray:
        """Friction and pumping power FMEP V_d omega/(4 pi), W: the Willans intercept."""
        w = np.asarray(speed_rad_s, dtype=np.float64)
        return self.fmep_pa(w) * self.displacement_m3 * w / (4.0 * np.pi)

    def willans_efficiency(self, speed_rad_s: ArrayLike) -> FloatArray:
        """Willans slope e(omega), linear in the table, constant beyond it."""
        return np.interp(np.asarray(speed_rad_s, dtype=np.float64), self._we_speed, self._we_eff)

    def willans_fuel_power_w(self, speed_rad_s: ArrayLike, torque_nm: ArrayLike) -> FloatArray:
        """The Willans line's (P_eng + P_fric)/e(omega), W (no envelope check)."""
        w = np.asarray(speed_rad_s, dtype=np.float64)
        tau = np.asarray(torque_nm, dtype=np.float64)
        return (w * tau + self.friction_power_w(w)) / self.willans_efficiency(w)

    def base_fuel_power_w(self, speed_rad_s: ArrayLike, torque_nm: ArrayLike) -> FloatArray:
        """The Willans line's fuel, W, lifted at light load to a published map's no-load
        fuel under ``light_load_fuel`` (docs/modelling.md §6.12; speed held to the range)."""
        p_fuel = self.willans_fuel_power_w(speed_rad_s, torque_nm)
        if self.light_load is None:
            return p_fuel
        return p_fuel + self.light_load.rise_w(speed_rad_s, torque_nm)

    def fuel_power_w(self, speed_rad_s: ArrayLike, torque_nm: ArrayLike) -> FloatArray:
        """LHV m_f, W (no envelope check): the base fuel (:meth:`base_fuel_power_w`), raised
        by the first-law cycle's factor where that cycle cannot deliver its work (§6.11)."""
        p_fuel = self.base_fuel_power_w(speed_rad_s, torque_nm)
        if self.first_law is None:
            return p_fuel
        w, tau = np.broadcast_arrays(np.asarray(speed_rad_s, float), np.asarray(torque_nm, float))
        factor = self.first_law.lookup(w.ravel(), tau.ravel())["fuel_factor"]
        return p_fuel * factor.reshape(w.shape)

    def air_path(
        self, speed_rad_s: ArrayLike, p_fuel_w: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Intake manifold pressure (Pa), temperature (K) and air flow (mol/s).

        Boost rises with the fuel energy per cycle, normalised by its full-load maximum.
        """
        c = self.cfg
        w = np.asarray(speed_rad_s, dtype=np.float64)
        q_cycle = np.asarray(p_fuel_w, dtype=np.float64) * 4.0 * np.pi / w
        load = np.clip(q_cycle / self._q_cycle_max_j, 0.0, 1.0)
        pr = 1.0 + (c.boost_pressure_ratio_max - 1.0) * load**c.boost_load_exponent
        if c.boost_pressure_ratio_max > 1.0:
            rise = (pr - 1.0) / (c.boost_pressure_ratio_max - 1.0)
        else:
            rise = np.zeros_like(pr)
        t_im = self.t0_k + (c.intake_temp_full_load_k - self.t0_k) * rise
        p_im = self.p0_pa * pr
        n_air = c.volumetric_efficiency * p_im * self.displacement_m3 / (R_GAS * t_im)
        return p_im, t_im, n_air * w / (4.0 * np.pi)

    def exhaust_mole_fractions(self, lambda_: ArrayLike) -> FloatArray:
        """Exhaust composition over :data:`.thermo.SPECIES`, shape ``lambda_.shape + (5,)``."""
        lam = _finite("lambda_", lambda_)
        if np.any(lam <= 1.0):
            raise ValueError("lean combustion needs lambda > 1")
        return self._exhaust_moles(lam)[1]

    def _exhaust_moles(self, lam: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Moles per mole of fuel: intake nu_I, exhaust fractions f_E, exhaust nu_E."""
        f_i = self.env.mole_fractions
        x, y = self.fuel.x, self.fuel.y
        n_i = lam * self.fuel.o2_per_fuel / f_i[O2]
        nu_i = n_i[..., None] * f_i
        change = np.zeros(5)
        change[CO2], change[H2O], change[O2] = x, y / 2.0, -self.fuel.o2_per_fuel
        nu_e = nu_i + change
        return nu_i, nu_e / nu_e.sum(axis=-1, keepdims=True), nu_e

    def exhaust_temperature_k(
        self, speed_rad_s: ArrayLike, p_fuel_w: ArrayLike, h_exh_w: ArrayLike
    ) -> FloatArray:
        """T_exh (K) of burning ``p_fuel_w`` at ``speed_rad_s`` with the exhaust carrying
        ``h_exh_w`` over the intake (referred to T0): step 5's closure of the first law."""
        args = (speed_rad_s, p_fuel_w, h_exh_w)
        shape = np.broadcast_shapes(*(np.shape(x) for x in args))
        w, p_fuel, h_exh = (np.broadcast_to(np.asarray(x, float), shape).ravel() for x in args)
        _, t_im, n_air = self.air_path(w, p_fuel)
        n_f = p_fuel / self.cfg.lhv_j_per_kg / self.fuel.molar_mass_kg_per_mol
        lam = n_air * self.env.mole_fractions[O2] / (n_f * self.fuel.o2_per_fuel)
        _, f_e, nu_e = self._exhaust_moles(lam)
        t_exh = self._exhaust_temperature_k(h_exh, t_im, n_air, f_e, n_f * nu_e.sum(axis=-1))
        return t_exh.reshape(shape)

    def _exhaust_temperature_k(self, h_exh, t_im, n_air, f_e, n_exh) -> FloatArray:
        f_i, t0 = self.env.mole_fractions, self.t0_k
        h_in = n_air * (
            thermo.mixture_enthalpy_molar(t_im, f_i) - thermo.mixture_enthalpy_molar(t0, f_i)
        )
        h_target = thermo.mixture_enthalpy_molar(t0, f_e) + (h_exh + h_in) / n_exh
        return thermo.solve_temperature(h_target, f_e, np.full_like(h_exh, 700.0))

    # ---- the map --------------------------------------------------------------------
    def evaluate(self, speed_rad_s: ArrayLike, torque_nm: ArrayLike) -> EnginePoint:
        """Every energy and exergy quantity at (speed, torque), over any broadcast shape.

        Raises:
            ValueError: a non-finite speed or torque.
        """
        w_req = _finite("speed_rad_s", speed_rad_s)
        tau_req = _finite("torque_nm", torque_nm)
        w_req, tau_req = np.broadcast_arrays(w_req, tau_req)
        shape = w_req.shape
        feasible = self.is_feasible(w_req, tau_req)
        w = np.clip(w_req, self.speed_min_rad_s, self.speed_max_rad_s).ravel()
        tau = np.clip(tau_req.ravel(), 0.0, self.full_load_torque_nm(w))
        parts = [
            self._evaluate_flat(w[i : i + _CHUNK], tau[i : i + _CHUNK])
            for i in range(0, w.size, _CHUNK)
        ]
        out = {
            k: (np.concatenate([p[k] for p in parts]) if parts else np.empty(0)).reshape(shape)
            for k in (parts[0] if parts else self._evaluate_flat(w[:0], tau[:0]))
        }
        out["speed_rpm"] = w_req / RPM_TO_RAD_S
        out["torque_nm"] = np.array(tau_req, dtype=np.float64)
        return EnginePoint(**out, feasible=feasible)

    def _evaluate_flat(self, w: FloatArray, tau: FloatArray) -> dict[str, FloatArray]:
        c, env, fuel, t0 = self.cfg, self.env, self.fuel, self.t0_k
        f_i = env.mole_fractions

        # 1. friction and fuel
        p_eng = w * tau
        p_fric = self.friction_power_w(w)
        p_fuel = self.base_fuel_power_w(w, tau)
        first_law = None if self.first_law is None else self.first_law.lookup(w, tau)
        if first_law is not None:
            p_fuel = p_fuel * first_law["fuel_factor"]
        m_f = p_fuel / c.lhv_j_per_kg
        n_f = m_f / fuel.molar_mass_kg_per_mol

        # 2. air path
        p_im, t_im, n_air = self.air_path(w, p_fuel)
        lam = n_air * f_i[O2] / (n_f * fuel.o2_per_fuel)
        if np.any(lam <= 1.0):
            raise RuntimeError(
                f"the air path gives lambda = {lam.min():.3f} <= 1 somewhere: this lean-"
                "combustion model needs more boost (boost_pressure_ratio_max) or less fuel"
            )
        nu_i, f_e, nu_e = self._exhaust_moles(lam)
        n_exh = n_f * nu_e.sum(axis=-1)

        # 3., 4. in-cylinder cycle: wall heat, T_cyl and P_cyl
        if first_law is None:
            q_cyl, t_cyl, p_cyl = self.cycle.wall_heat(w, p_fuel, p_im, n_air, f_i)
        else:
            q_cyl = first_law["wall_share"] * p_fuel
            t_cyl, p_cyl = first_law["t_cyl_k"], first_law["p_cyl_pa"]

        # 5. exhaust
        h_exh = p_fuel - p_eng - q_cyl - p_fric
        t_exh = self._exhaust_temperature_k(h_exh, t_im, n_air, f_e, n_exh)

        # 6. exergy (Table 1)
        x_fuel = fuel.exergy_factor * p_fuel
        x_intake = n_air * env.flow_exergy_molar(t_im, np.broadcast_to(f_i, (w.size, 5)))
        x_work = -p_eng
        x_heat = (1.0 - t0 / t_cyl) * (-q_cyl)
        x_exh = -n_exh * env.flow_exergy_molar(t_exh, f_e)
        g = thermo.gibbs_molar(t_cyl)
        standard = (
            fuel.gibbs_molar(t_cyl)
            - fuel.x * g[:, CO2]
            - fuel.y / 2.0 * g[:, H2O]
            + fuel.o2_per_fuel * g[:, O2]
        )
        rt = R_GAS * t_cyl
        inert = sum(nu_i[:, k] * np.log(f_i[k] / f_e[:, k]) for k in (N2, AR))
        p_std = thermo.STANDARD_PRESSURE_PA
        # Table 1's P0 in ln(f P_cyl/P0) is the standard pressure of its g°: P° = 1 bar
        active = sum(
            nu_i[:, k] * np.log(f_i[k] * p_cyl / p_std)
            - nu_e[:, k] * np.log(f_e[:, k] * p_cyl / p_std)
            for k in (O2, CO2, H2O)
        )
        x_comb = -(t0 / t_cyl) * n_f * (standard + rt * inert + rt * active)
        x_fric = -p_fric
        x_others = -(x_fuel + x_intake + x_work + x_heat + x_exh + x_comb + x_fric)

        return {
            "p_eng_w": p_eng,
            "fuel_g_s": m_f * 1e3,
            "p_fuel_w": p_fuel,
            "p_fric_w": p_fric,
            "q_cyl_w": q_cyl,
            "h_exh_w": h_exh,
            "t_exh_k": t_exh,
            "x_fuel_w": x_fuel,
            "x_intake_w": x_intake,
            "x_work_w": x_work,
            "x_heat_w": x_heat,
            "x_exh_w": x_exh,
            "x_comb_w": x_comb,
            "x_fric_w": x_fric,
            "x_others_w": x_others,
            "t_cyl_k": t_cyl,
            "p_cyl_bar": p_cyl / 1e5,
            "lambda_": lam,
        }
