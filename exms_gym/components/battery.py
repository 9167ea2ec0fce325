"""Battery pack: zero-order equivalent circuit, lumped thermal model, exergy (paper §2.4).

124s5p pack of LG Chem INR21700-M50 cells (NMC811 / graphite-SiOx, 4.85 Ah), cells taken
electrically and thermally identical, so the pack is the cell scaled up:
R0_pack = N_S/N_P·R0_cell, OCV_pack = N_S·OCV_cell, Q_batt = N_P·Q_cell.

Parameters (``battery`` section of the vehicle config):

================================  ======  ============  =========================================
Parameter                         Unit    Default       Source
================================  ======  ============  =========================================
n_series, n_parallel              --      124, 5        Paper §2.4, Table 2
cell_capacity_ah                  A h     4.85          Paper Table 2; LG INR21700-M50 (ref. [31])
cell_thermal_capacity_j_per_k     J/K     156.4         Paper Table 2 (ref. [31])
cell_heat_transfer_coeff_w_per_k  W/K     0.2085        Paper Table 2 (ref. [31])
max_discharge_c_rate              1/h     6             docs/modelling.md §4 (cell current limit)
max_charge_c_rate                 1/h     6             docs/modelling.md §4 (cell current limit)
electrical_temperature_c          °C      25            docs/modelling.md §4: OCV, R0 taken at 25 °C
stoich_neg_soc0, _soc100          --      0.0279, 0.9014  Chen et al. 2020, Table VII
stoich_pos_soc0, _soc100          --      0.9084, 0.2661  Chen et al. 2020, Table VII
entropic_coeff_v_per_k            V/K     -1e-4         docs/modelling.md §4, order of O'Regan et al. 2022
r0_soc, r0_cell_ohm               --, Ohm  table        docs/modelling.md §4: shape approximation of Fig. 2
================================  ======  ============  =========================================

Datasets:

- Open-circuit voltage: the electrode open-circuit-potential fits of Chen et al.,
  "Development of experimental techniques for parameterization of multi-scale lithium-ion
  battery models", J. Electrochem. Soc. 167 (2020) 080534, for the LG M50 (published
  equations, here as facts with their source):
  graphite U_n(x) = 1.9793·exp(−39.3631x) + 0.2482 − 0.0909·tanh(29.8538(x − 0.1234))
  − 0.04478·tanh(14.9159(x − 0.2769)) − 0.0205·tanh(30.4444(x − 0.6103));
  NMC811 U_p(y) = −0.8090y + 4.4875 − 0.0428·tanh(18.5138(y − 0.5542))
  − 17.7326·tanh(15.7890(y − 0.3117)) + 17.5842·tanh(15.9308(y − 0.3120)).
  Stoichiometries are linear in SOC between the 0 % and 100 % values of the config;
  OCV_cell = U_p(y) − U_n(x) + (dOCV/dT)·(T − 298.15 K).
- Internal resistance: the config's R0_cell(SOC) table is a shape approximation of the
  paper's Fig. 2 (1C discharge pulses at 25 °C, ref. [31]); the underlying measurements
  are not public. Linear interpolation between its breakpoints.

Model:

- Current (Eq. 5): I = (OCV − sqrt(OCV² − 4·R0·P))/(2·R0), P > 0 discharging, computed
  as 2P/(OCV + sqrt(OCV² − 4·R0·P)) (the same root, without cancellation at small P).
  A negative discriminant (more power than the pack can give) is flagged infeasible, with
  the maximum-power current OCV/(2·R0) as a finite placeholder.
- SOC rate: dSOC/dt = −I/Q_batt; ``step`` integrates it by explicit Euler.
- Thermal (Eq. 6), per cell: C_cell·dT/dt = R0_cell·I_cell² + h·(T0 − T); the pack heat
  is N_S·N_P times a cell's.
- Exergy (Eq. 7), pack: electrochemical exergy released OCV·I, electrical work leaving
  −P_batt, destruction −(T0/T)·R0·I², heat (1 − T0/T)·Q_heat, thermal exergy stored
  (1 − T0/T)·C_pack·dT/dt. OCV and R0 are at the electrical temperature (docs/modelling.md §4).

Example:

>>> from exms_gym.config import load_vehicle_config
>>> cfg = load_vehicle_config()
>>> pack = BatteryPack(cfg.battery, cfg.reference)
>>> i, ok = pack.current_a(0.6, 20e3)
>>> bool(ok), 40.0 < float(i) < 45.0
(True, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exms_gym.checks import finite as _finite
from exms_gym.config import BatteryConfig, ReferenceConfig

__all__ = ["BatteryPack", "BatteryStep", "ocp_graphite_v", "ocp_nmc811_v"]

_T_OCV_REF_K = 298.15  # reference temperature of the OCP fits (Chen et al. 2020)


def _temperature(name: str, x: object) -> np.ndarray:
    arr = _finite(name, x)
    if np.any(arr <= 0.0):
        raise ValueError(f"{name} must be above absolute zero (minimum given {arr.min()!r})")
    return arr


def ocp_graphite_v(x) -> np.ndarray:
    """Open-circuit potential of the LG M50 graphite-SiOx electrode, V (Chen et al. 2020)."""
    x = np.asarray(x, dtype=float)
    return (
        1.9793 * np.exp(-39.3631 * x)
        + 0.2482
        - 0.0909 * np.tanh(29.8538 * (x - 0.1234))
        - 0.04478 * np.tanh(14.9159 * (x - 0.2769))
        - 0.0205 * np.tanh(30.4444 * (x - 0.6103))
    )


def ocp_nmc811_v(y) -> np.ndarray:
    """Open-circuit potential of the LG M50 NMC811 electrode, V (Chen et al. 2020)."""
    y = np.asarray(y, dtype=float)
    return (
        -0.8090 * y
        + 4.4875
        - 0.0428 * np.tanh(18.5138 * (y - 0.5542))
        - 17.7326 * np.tanh(15.7890 * (y - 0.3117))
        + 17.5842 * np.tanh(15.9308 * (y - 0.3120))
    )


@dataclass(frozen=True)
class BatteryStep:
    """One explicit-Euler step of the pack: next SOC, pack and cell currents, and flags.

    ``feasible_power``: the power can be delivered at all (Eq. 5 has a real root);
    ``feasible_current``: the current lies within the C-rate limits.
    """

    soc_next: np.ndarray
    i_batt_a: np.ndarray
    i_cell_a: np.ndarray
    feasible_current: np.ndarray
    feasible_power: np.ndarray


class BatteryPack:
    """The 10.9 kWh 124s5p NMC pack (module docstring: the model and its data).

    Args:
        cfg: the ``battery`` section of the vehicle config.
        reference: the ``reference`` section (T0).
    """

    def __init__(self, cfg: BatteryConfig, reference: ReferenceConfig):
        self.cfg = cfg
        self.t0_k = float(reference.t0_k)
        self.n_series = cfg.n_series
        self.n_parallel = cfg.n_parallel
        self.n_cells = cfg.n_series * cfg.n_parallel
        self.capacity_c = cfg.capacity_c
        self.t_elec_k = cfg.electrical_temperature_c + 273.15
        self._r0_soc = np.asarray(cfg.r0_soc, dtype=float)
        self._r0_ohm = np.asarray(cfg.r0_cell_ohm, dtype=float)
        self._soc_lo = max(0.0, float(self._r0_soc[0]))
        self._soc_hi = min(1.0, float(self._r0_soc[-1]))

    def _soc(self, soc) -> np.ndarray:
        s = _finite("soc", soc)
        if np.any(s < self._soc_lo) or np.any(s > self._soc_hi):
            raise ValueError(
                f"soc must lie in [{self._soc_lo}, {self._soc_hi}] "
                f"(given {s.min()!r} to {s.max()!r})"
            )
        return s

    # ------------------------------------------------------------------ electrical
    def ocv_cell_v(self, soc, temp_k=None) -> np.ndarray:
        """Cell open-circuit voltage at ``soc`` and ``temp_k`` (default: electrical T), V."""
        s = self._soc(soc)
        t = self.t_elec_k if temp_k is None else _temperature("temp_k", temp_k)
        c = self.cfg
        x = c.stoich_neg_soc0 + s * (c.stoich_neg_soc100 - c.stoich_neg_soc0)
        y = c.stoich_pos_soc0 + s * (c.stoich_pos_soc100 - c.stoich_pos_soc0)
        return ocp_nmc811_v(y) - ocp_graphite_v(x) + c.entropic_coeff_v_per_k * (t - _T_OCV_REF_K)

    def ocv_pack_v(self, soc) -> np.ndarray:
        """Pack open-circuit voltage N_S·OCV_cell at the electrical temperature, V."""
        return self.n_series * self.ocv_cell_v(soc)

    def r0_cell_ohm(self, soc) -> np.ndarray:
        """Cell internal resistance, linear in the config table, Ohm."""
        return np.interp(self._soc(soc), self._r0_soc, self._r0_ohm)

    def r0_pack_ohm(self, soc) -> np.ndarray:
        """Pack internal resistance N_S/N_P·R0_cell, Ohm."""
        return self.n_series / self.n_parallel * self.r0_cell_ohm(soc)

    def current_a(self, soc, p_batt_w) -> tuple[np.ndarray, np.ndarray]:
        """Pack current for terminal power ``p_batt_w`` (> 0 discharging), Eq. (5).

        Returns ``(i_batt_a, feasible)``; where the power exceeds what the pack can give
        (negative discriminant) ``feasible`` is False and the current is the
        maximum-power current OCV/(2·R0).
        """
        p = _finite("p_batt_w", p_batt_w)
        ocv = self.ocv_pack_v(soc)
        r0 = self.r0_pack_ohm(soc)
        disc = ocv * ocv - 4.0 * r0 * p
        feasible = disc >= 0.0
        root = np.sqrt(np.where(feasible, disc, 0.0))
        i = np.where(feasible, 2.0 * p / (ocv + root), ocv / (2.0 * r0))
        return i, feasible

    def terminal_power_w(self, soc, i_batt_a) -> np.ndarray:
        """Terminal power OCV·I − R0·I² at pack current ``i_batt_a``, W."""
        i = _finite("i_batt_a", i_batt_a)
        return self.ocv_pack_v(soc) * i - self.r0_pack_ohm(soc) * i * i

    def soc_rate_per_s(self, i_batt_a) -> np.ndarray:
        """dSOC/dt = −I/Q_batt, 1/s."""
        return -_finite("i_batt_a", i_batt_a) / self.capacity_c

    def cell_current_a(self, i_batt_a) -> np.ndarray:
        """Current of one cell, I/N_P, A."""
        return _finite("i_batt_a", i_batt_a) / self.n_parallel

    def current_limits_a(self) -> tuple[float, float]:
        """Pack current limits (i_min, i_max) from the C-rates; charge is negative, A."""
        one_c = self.capacity_c / 3600.0
        return -self.cfg.max_charge_c_rate * one_c, self.cfg.max_discharge_c_rate * one_c

    def power_limits_w(self, soc) -> tuple[np.ndarray, np.ndarray]:
        """Terminal power at the current limits (p_min < 0 < p_max), W.

        The discharge limit is taken at the smaller of the current limit and the
        maximum-power current OCV/(2·R0), so that it is always deliverable.
        """
        i_min, i_max = self.current_limits_a()
        ocv = self.ocv_pack_v(soc)
        r0 = self.r0_pack_ohm(soc)
        i_hi = np.minimum(i_max, ocv / (2.0 * r0))
        return ocv * i_min - r0 * i_min * i_min, ocv * i_hi - r0 * i_hi * i_hi

    def step(self, soc, p_batt_w, dt_s: float = 1.0) -> BatteryStep:
        """Advance SOC by ``dt_s`` at terminal power ``p_batt_w`` (explicit Euler)."""
        dt = float(_finite("dt_s", dt_s))
        if dt <= 0.0:
            raise ValueError(f"dt_s must be positive (given {dt!r})")
        s = self._soc(soc)
        i, feasible_power = self.current_a(s, p_batt_w)
        i_min, i_max = self.current_limits_a()
        return BatteryStep(
            soc_next=s + self.soc_rate_per_s(i) * dt,
            i_batt_a=i,
            i_cell_a=self.cell_current_a(i),
            feasible_current=(i >= i_min) & (i <= i_max),
            feasible_power=feasible_power,
        )

    # ------------------------------------------------------------------ thermal
    def cell_heat_flow_w(self, t_cell_k) -> np.ndarray:
        """Heat a cell receives from the surroundings, h·(T0 − T) (Eq. 6), W."""
        t = _temperature("t_cell_k", t_cell_k)
        return self.cfg.cell_heat_transfer_coeff_w_per_k * (self.t0_k - t)

    def temperature_rate_k_per_s(self, t_cell_k, i_cell_a, soc) -> np.ndarray:
        """dT_cell/dt = (R0_cell·I_cell² + h·(T0 − T))/C_cell (Eq. 6), K/s."""
        i = _finite("i_cell_a", i_cell_a)
        joule = self.r0_cell_ohm(soc) * i * i
        return (joule + self.cell_heat_flow_w(t_cell_k)) / self.cfg.cell_thermal_capacity_j_per_k

    # ------------------------------------------------------------------ exergy
    def exergy(self, soc, i_batt_a, t_batt_k) -> dict[str, np.ndarray]:
        """Exergy rates of the pack, W (Eq. 7).

        Keys: ``x_chem_w`` = OCV·I (electrochemical exergy released), ``x_work_w`` =
        −P_batt (electrical work leaving), ``x_dest_w`` = −(T0/T)·R0·I², ``x_heat_w`` =
        (1 − T0/T)·Q_heat,batt, ``x_stored_w`` = (1 − T0/T)·C_pack·dT/dt.
        Balance: x_chem + x_work + x_dest + x_heat − x_stored = 0.
        """
        i = _finite("i_batt_a", i_batt_a)
        t = _temperature("t_batt_k", t_batt_k)
        ocv = self.ocv_pack_v(soc)
        r0 = self.r0_pack_ohm(soc)
        joule = r0 * i * i
        p_batt = ocv * i - joule
        carnot = 1.0 - self.t0_k / t
        q_heat = self.n_cells * self.cell_heat_flow_w(t)
        i_cell = i / self.n_parallel
        stored = self.n_cells * self.r0_cell_ohm(soc) * i_cell * i_cell + q_heat
        terms = {
            "x_chem_w": ocv * i,
            "x_work_w": -p_batt,
            "x_dest_w": -self.t0_k / t * joule,
            "x_heat_w": carnot * q_heat,
            "x_stored_w": carnot * stored,
        }
        shape = np.broadcast_shapes(*(v.shape for v in terms.values()))
        return {k: np.broadcast_to(v, shape).copy() for k, v in terms.items()}
