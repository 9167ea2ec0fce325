"""Ideal-gas species properties, the reference environment and the fuel, for exergy.

Species data: the NASA 7-coefficient polynomials that ship with Cantera (``gri30.yaml``;
GRI-Mech 3.0, whose thermo is the Burcat/NASA set), read once and evaluated with numpy
over arrays of any shape. Per mole, at the standard pressure P° = 1 bar:

    cp/R = a1 + a2 T + a3 T^2 + a4 T^3 + a5 T^4
    h/(RT) = a1 + a2 T/2 + a3 T^2/3 + a4 T^3/4 + a5 T^4/5 + a6/T
    s°/R = a1 ln T + a2 T + a3 T^2/2 + a4 T^3/3 + a5 T^4/4 + a7
    g° = h - T s°

with the low-temperature set below the species' mid temperature and the high set above.
``h`` includes the enthalpy of formation (the JANAF/Cantera convention), so reaction
enthalpies and Gibbs functions come straight out of differences.

Species axis: every property function returns an array of shape ``T.shape + (5,)``,
ordered as :data:`SPECIES` = N2, O2, CO2, H2O, AR. The paper's Table 1 names the set
S = {N2, CO2, H2O, O2}; the reference environment's "rest, inert" (0.83 %, mostly argon
in the Moran-Shapiro/Szargut atmosphere) is carried as AR, so that the intake air *is*
the reference environment and every composition sums to one.

Reference environment (docs/modelling.md §1, paper §2.1): T0, P0 and mole fractions f0 from the
``reference`` config section, AR = 1 - sum of the others. The paper's Table 1 forms,
per mole of species sigma:

    psi_ph(T) = (h(T) - T0 s°(T)) - (h(T0) - T0 s°(T0))     (thermal part, at P0)
    psi_ch(f) = R T0 ln(f / f0)

A stream of ``n_dot`` mol/s with mole fractions f at T carries
sum_sigma n_dot f_sigma (psi_ch + psi_ph); a species absent from the stream (f = 0)
contributes nothing (the limit f ln f -> 0).

Fuel C_xH_y (:class:`Fuel`): molar mass from Cantera's atomic weights; chemical exergy
by the paper's Eq. (12), read with the H/C ratio y/x (docs/modelling.md §6),

    phi = 1.04224 + 0.011925 y/x - 0.042/x          (1.0616 for C12H23)
    eps_ch = phi LHV M_f      (J/mol).

The standard enthalpy h_f(T0) is the one consistent with the configured LHV, products
CO2 and H2O vapour at T0 from the same Cantera data:

    LHV M_f = h_f + (x + y/4) h_O2(T0) - x h_CO2(T0) - (y/2) h_H2O(T0).

The fuel's Gibbs function is taken from the same chemical exergy: the fuel's exergy is
the work of burning it reversibly with O2 drawn from, and CO2 and H2O rejected to, the
reference environment (Szargut; Kotas, *The exergy method of thermal plant analysis*,
ch. 2),

    eps_ch = g_f(T0) + (x + y/4) mu0_O2 - x mu0_CO2 - (y/2) mu0_H2O,
    mu0_sigma = g°_sigma(T0) + R T0 ln f0_sigma,

so g_f(T0) = eps_ch - (x + y/4) mu0_O2 + x mu0_CO2 + (y/2) mu0_H2O and
s_f(T0) = (h_f(T0) - g_f(T0))/T0 (about 515 J/(mol K) for C12H23, between the liquid
and vapour entropies of n-dodecane, 490 and 625 J/(mol K)). This choice makes Eq. (12)
and Table 1's combustion term use one and the same fuel, so the engine's exergy balance
is consistent. Above T0 the fuel's enthalpy and entropy rise as those of gaseous
n-dodecane (``c12h26`` in Cantera's ``nDodecane_Reitz.yaml``), scaled by the atom count
(x + y)/38; the heat of vaporisation (about 0.6 % of the LHV) is neglected.

Parameter | Unit | Default | Source
--- | --- | --- | ---
``reference.t0_c`` (T0) | °C | 25 | Paper §2.1
``reference.p0_bar`` (P0) | bar | 1 | Paper §2.1
``reference.mole_fraction_*`` (f0) | - | N2 .7567, O2 .2035, H2O .0312, CO2 .0003 | docs/modelling.md §1
AR (f0) | - | 0.0083 | the inert rest of the reference environment
NASA-7 coefficients | - | ``gri30.yaml`` | Cantera data (GRI-Mech 3.0 thermo)
``engine.fuel_carbon_atoms`` (x) | - | 12 | docs/modelling.md §6 (C12H23)
``engine.fuel_hydrogen_atoms`` (y) | - | 23 | docs/modelling.md §6 (C12H23)
``engine.lhv_j_per_kg`` (LHV) | J/kg | 43.0e6 | docs/modelling.md §6
fuel Δh(T), Δs(T) | - | n-dodecane gas × (x+y)/38 | Cantera ``nDodecane_Reitz.yaml``
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exms_gym.config import EngineConfig, ReferenceConfig

FloatArray = NDArray[np.float64]

SPECIES: tuple[str, ...] = ("N2", "O2", "CO2", "H2O", "AR")
"""Species order of every last axis in this module."""
N2, O2, CO2, H2O, AR = range(5)

R_GAS = 8.314462618
"""Molar gas constant, J/(mol K) (CODATA 2018, as Cantera's ``gas_constant``/1000)."""

STANDARD_PRESSURE_PA = 1e5
"""P° of every standard property here (s°, g°): 1 bar. Cantera's NASA data refer to 1 atm;
their entropy constants are shifted by ln(101325/1e5) on loading."""

T_MIN_K = 200.0
T_MAX_K = 3500.0
"""Temperature range where every species' polynomials are valid (gri30: O2, CO2, H2O
up to 3500 K; N2 and AR are fitted from 300 K, and T0 = 298.15 K is used as Cantera
itself uses it, on the low branch)."""

_SPECIES_FILE = "gri30.yaml"
_FUEL_FILE = "nDodecane_Reitz.yaml"
_FUEL_PROXY = "c12h26"
_FUEL_PROXY_ATOMS = 12 + 26


@dataclass(frozen=True)
class Nasa7:
    """NASA-7 coefficients of a set of species: mid temperatures and both branches."""

    t_mid_k: FloatArray  # (n,)
    low: FloatArray  # (n, 7), T < t_mid
    high: FloatArray  # (n, 7), T >= t_mid


def _read_nasa7(file: str, names: tuple[str, ...]) -> Nasa7:
    import cantera as ct

    sol = ct.Solution(file)
    t_mid, low, high = [], [], []
    for name in names:
        thermo = sol.species(name).thermo
        if type(thermo).__name__ != "NasaPoly2":
            raise TypeError(f"{file}: species {name} is not NASA-7 data ({type(thermo)})")
        c = np.array(thermo.coeffs, dtype=np.float64)
        # Cantera layout: [T_mid, high-T a1..a7, low-T a1..a7]; s° of the data refers to
        # the data's reference pressure (1 atm): shift a7 so that s° refers to 1 bar
        shift = np.log(thermo.reference_pressure / STANDARD_PRESSURE_PA)
        c[7] += shift
        c[14] += shift
        t_mid.append(c[0])
        high.append(c[1:8])
        low.append(c[8:15])
    return Nasa7(np.array(t_mid), np.array(low), np.array(high))


@functools.cache
def species_coefficients() -> Nasa7:
    """NASA-7 data of :data:`SPECIES`, read from Cantera once per process."""
    return _read_nasa7(_SPECIES_FILE, SPECIES)


@functools.cache
def fuel_proxy_coefficients() -> Nasa7:
    """NASA-7 data of gaseous n-dodecane, the shape of the fuel's h(T) and s(T)."""
    return _read_nasa7(_FUEL_FILE, (_FUEL_PROXY,))


@functools.cache
def atomic_weight_kg_per_mol(element: str) -> float:
    import cantera as ct

    return float(ct.Solution(_SPECIES_FILE).atomic_weight(element)) / 1000.0


def _temperature(t_k: ArrayLike, name: str = "temperature") -> FloatArray:
    t = np.asarray(t_k, dtype=np.float64)
    bad = ~np.isfinite(t) | (t < T_MIN_K) | (t > T_MAX_K)
    if np.any(bad):
        idx = tuple(np.argwhere(bad)[0])
        raise ValueError(
            f"{name} must be finite and within [{T_MIN_K}, {T_MAX_K}] K (the range of the "
            f"NASA-7 species data), got {t[idx]} at index {idx}"
        )
    return t


def _coeffs_at(t: FloatArray, data: Nasa7) -> FloatArray:
    """Coefficients of the branch in force, shape ``t.shape + (n, 7)``."""
    above = (t[..., None] >= data.t_mid_k)[..., None]
    return np.where(above, data.high, data.low)


def _cp_r(t: FloatArray, a: FloatArray) -> FloatArray:
    tt = t[..., None]
    return a[..., 0] + tt * (a[..., 1] + tt * (a[..., 2] + tt * (a[..., 3] + tt * a[..., 4])))


def _h_rt(t: FloatArray, a: FloatArray) -> FloatArray:
    tt = t[..., None]
    poly = a[..., 0] + tt * (
        a[..., 1] / 2 + tt * (a[..., 2] / 3 + tt * (a[..., 3] / 4 + tt * a[..., 4] / 5))
    )
    return poly + a[..., 5] / tt


def _s_r(t: FloatArray, a: FloatArray) -> FloatArray:
    tt = t[..., None]
    poly = tt * (a[..., 1] + tt * (a[..., 2] / 2 + tt * (a[..., 3] / 3 + tt * a[..., 4] / 4)))
    return a[..., 0] * np.log(tt) + poly + a[..., 6]


def cp_molar(t_k: ArrayLike) -> FloatArray:
    """Isobaric heat capacity of each species, J/(mol K), shape ``T.shape + (5,)``."""
    t = _temperature(t_k)
    return R_GAS * _cp_r(t, _coeffs_at(t, species_coefficients()))


def enthalpy_molar(t_k: ArrayLike) -> FloatArray:
    """Enthalpy (formation included) of each species, J/mol, shape ``T.shape + (5,)``."""
    t = _temperature(t_k)
    return R_GAS * t[..., None] * _h_rt(t, _coeffs_at(t, species_coefficients()))


def entropy_molar(t_k: ArrayLike) -> FloatArray:
    """Standard entropy s°(T) at P° = 1 bar of each species, J/(mol K)."""
    t = _temperature(t_k)
    return R_GAS * _s_r(t, _coeffs_at(t, species_coefficients()))


def gibbs_molar(t_k: ArrayLike) -> FloatArray:
    """Standard Gibbs function g°(T) = h - T s° of each species, J/mol."""
    t = _temperature(t_k)
    a = _coeffs_at(t, species_coefficients())
    return R_GAS * t[..., None] * (_h_rt(t, a) - _s_r(t, a))


def _fractions(f: ArrayLike, name: str = "mole fractions") -> FloatArray:
    x = np.asarray(f, dtype=np.float64)
    if x.shape[-1:] != (len(SPECIES),):
        raise ValueError(f"{name} need a last axis of {len(SPECIES)} species {SPECIES}")
    if not np.all(np.isfinite(x)) or np.any(x < 0.0):
        raise ValueError(f"{name} must be finite and non-negative")
    if not np.allclose(x.sum(axis=-1), 1.0, rtol=0.0, atol=1e-9):
        raise ValueError(f"{name} must sum to one over {SPECIES}")
    return x


def _mixture_coeffs(x: FloatArray) -> tuple[float, FloatArray, FloatArray]:
    """Mole-fraction-weighted coefficients (the NASA forms are linear in them)."""
    data = species_coefficients()
    t_mid = float(data.t_mid_k[0])
    if not np.all(data.t_mid_k == t_mid):
        raise RuntimeError("mixture coefficients need one common mid temperature")
    # einsum, not BLAS: no thread pool for these small contractions
    mix = np.einsum
    return t_mid, mix("...k,kj->...j", x, data.low), mix("...k,kj->...j", x, data.high)


def _mixture_at(t: FloatArray, x: FloatArray) -> FloatArray:
    t_mid, low, high = _mixture_coeffs(x)
    return np.where((t >= t_mid)[..., None], high, low)[..., None, :]


def mixture_enthalpy_molar(t_k: ArrayLike, f: ArrayLike) -> FloatArray:
    """Enthalpy of an ideal-gas mixture, J/mol of mixture: sum f h(T)."""
    t = _temperature(t_k)
    return R_GAS * t * _h_rt(t, _mixture_at(t, _fractions(f)))[..., 0]


def mixture_cp_molar(t_k: ArrayLike, f: ArrayLike) -> FloatArray:
    """Isobaric heat capacity of an ideal-gas mixture, J/(mol K)."""
    t = _temperature(t_k)
    return R_GAS * _cp_r(t, _mixture_at(t, _fractions(f)))[..., 0]


def mixture_entropy_molar(t_k: ArrayLike, p_pa: ArrayLike, f: ArrayLike) -> FloatArray:
    """Entropy of an ideal-gas mixture at pressure p, J/(mol K): sum f (s° - R ln(f p/P°))."""
    x = _fractions(f)
    t = _temperature(t_k)
    p = np.asarray(p_pa, dtype=np.float64)
    if not np.all(np.isfinite(p)) or np.any(p <= 0.0):
        raise ValueError("p_pa must be finite and positive")
    safe = np.where(x > 0.0, x, 1.0)
    mix = np.sum(np.where(x > 0.0, x * np.log(safe), 0.0), axis=-1) + np.log(
        p / STANDARD_PRESSURE_PA
    )
    return R_GAS * (_s_r(t, _mixture_at(t, x))[..., 0] - mix)


def solve_temperature(
    h_target_j_per_mol: ArrayLike,
    f: ArrayLike,
    t_guess_k: ArrayLike = 1000.0,
    *,
    constant_volume: bool = False,
    tol_k: float = 1e-9,
    max_iter: int = 30,
) -> FloatArray:
    """Temperature at which a mixture has the given molar enthalpy (or internal energy).

    Vectorized Newton on h(T) = target (cp = dh/dT), or on u(T) = h - R T with
    ``constant_volume``; every point iterates together until all have converged, the
    iterates held within the data's range. Raises where the target lies outside that
    range, or if the iteration does not converge.
    """
    x = _fractions(f)
    target = np.asarray(h_target_j_per_mol, dtype=np.float64)
    shape = np.broadcast_shapes(target.shape, x.shape[:-1], np.shape(t_guess_k))
    t = np.broadcast_to(np.asarray(t_guess_k, dtype=np.float64), shape).copy()
    t_mid, low, high = _mixture_coeffs(x)
    low, high = low[..., None, :], high[..., None, :]
    for _ in range(max_iter):
        a = np.where((t >= t_mid)[..., None, None], high, low)
        h = R_GAS * t * _h_rt(t, a)[..., 0]
        cp = R_GAS * _cp_r(t, a)[..., 0]
        if constant_volume:
            h = h - R_GAS * t
            cp = cp - R_GAS
        step = (h - target) / cp
        if not np.all(np.isfinite(step)):
            raise ValueError("temperature solve needs finite target enthalpies")
        t_new = np.clip(t - step, T_MIN_K, T_MAX_K)
        moved = np.abs(t_new - t)
        t = t_new
        if np.max(moved, initial=0.0) < tol_k:
            stuck = np.abs(step) > 1e3 * tol_k  # converged onto a bound, target beyond it
            if np.any(stuck):
                raise ValueError(
                    f"temperature solve: {np.count_nonzero(stuck)} target(s) lie outside "
                    f"the species data range [{T_MIN_K}, {T_MAX_K}] K"
                )
            return t
    raise RuntimeError(f"temperature solve did not converge in {max_iter} iterations")


@dataclass(frozen=True)
class ReferenceEnvironment:
    """Dead state for exergy: T0, P0 and the environment's mole fractions over SPECIES."""

    t0_k: float
    p0_pa: float
    mole_fractions: FloatArray  # (5,), sums to one

    @classmethod
    def from_config(cls, ref: ReferenceConfig) -> ReferenceEnvironment:
        f = [ref.mole_fraction_n2, ref.mole_fraction_o2, ref.mole_fraction_co2]
        f += [ref.mole_fraction_h2o]
        rest = 1.0 - sum(f)
        if rest <= 0.0:
            raise ValueError(
                "the reference environment needs an inert rest > 0 (carried as AR); the "
                f"configured N2, O2, CO2, H2O fractions sum to {sum(f):.6f}"
            )
        fr = np.array([*f, rest])
        fr.setflags(write=False)
        return cls(t0_k=ref.t0_k, p0_pa=ref.p0_pa, mole_fractions=fr)

    @functools.cached_property
    def _dead_state(self) -> FloatArray:
        return enthalpy_molar(self.t0_k) - self.t0_k * entropy_molar(self.t0_k)

    @functools.cached_property
    def chemical_potentials(self) -> FloatArray:
        """mu0 = g°(T0) + R T0 ln(f0 P0/P°) of each species in the environment, J/mol."""
        partial = self.mole_fractions * self.p0_pa / STANDARD_PRESSURE_PA
        return gibbs_molar(self.t0_k) + R_GAS * self.t0_k * np.log(partial)

    def physical_exergy_molar(self, t_k: ArrayLike) -> FloatArray:
        """psi_ph per species (Table 1): (h - T0 s°)(T) - (h - T0 s°)(T0), J/mol, >= 0."""
        t = _temperature(t_k)
        return enthalpy_molar(t) - self.t0_k * entropy_molar(t) - self._dead_state

    def chemical_exergy_molar(self, f: ArrayLike) -> FloatArray:
        """psi_ch per species (Table 1): R T0 ln(f/f0), J/mol; -inf where f = 0."""
        x = _fractions(f)
        with np.errstate(divide="ignore"):
            return R_GAS * self.t0_k * np.log(x / self.mole_fractions)

    def flow_exergy_molar(self, t_k: ArrayLike, f: ArrayLike) -> FloatArray:
        """Exergy of a stream per mole of mixture, J/mol: sum f (psi_ch + psi_ph) >= 0."""
        x = _fractions(f)
        t = _temperature(t_k)
        safe = np.where(x > 0.0, x, 1.0)
        ch = np.where(x > 0.0, x * np.log(safe / self.mole_fractions), 0.0)
        a = _mixture_at(t, x)  # the Table 1 sum, with mixture coefficients
        g0 = t * _h_rt(t, a)[..., 0] - self.t0_k * _s_r(t, a)[..., 0]
        ph = R_GAS * g0 - np.sum(x * self._dead_state, axis=-1)
        return R_GAS * self.t0_k * np.sum(ch, axis=-1) + ph


@dataclass(frozen=True)
class Fuel:
    """Hydrocarbon fuel C_xH_y: molar mass, LHV, chemical exergy and h, s, g per mole."""

    x: int
    y: int
    lhv_j_per_kg: float
    env: ReferenceEnvironment

    @classmethod
    def from_config(cls, engine: EngineConfig, env: ReferenceEnvironment) -> Fuel:
        return cls(
            x=engine.fuel_carbon_atoms,
            y=engine.fuel_hydrogen_atoms,
            lhv_j_per_kg=engine.lhv_j_per_kg,
            env=env,
        )

    @property
    def molar_mass_kg_per_mol(self) -> float:
        return self.x * atomic_weight_kg_per_mol("C") + self.y * atomic_weight_kg_per_mol("H")

    @property
    def o2_per_fuel(self) -> float:
        """Stoichiometric O2 demand, mol O2 per mol fuel: x + y/4."""
        return self.x + self.y / 4.0

    @property
    def exergy_factor(self) -> float:
        """Eq. (12) read with the H/C ratio y/x: phi = 1.04224 + 0.011925 y/x - 0.042/x."""
        return 1.04224 + 0.011925 * self.y / self.x - 0.042 / self.x

    @property
    def lhv_j_per_mol(self) -> float:
        return self.lhv_j_per_kg * self.molar_mass_kg_per_mol

    @property
    def chemical_exergy_j_per_mol(self) -> float:
        return self.exergy_factor * self.lhv_j_per_mol

    @functools.cached_property
    def enthalpy_t0_j_per_mol(self) -> float:
        """h_f(T0), consistent with the LHV (products CO2 and H2O vapour at T0)."""
        h = enthalpy_molar(self.env.t0_k)
        products = self.x * h[CO2] + self.y / 2.0 * h[H2O] - self.o2_per_fuel * h[O2]
        return float(self.lhv_j_per_mol + products)

    @functools.cached_property
    def gibbs_t0_j_per_mol(self) -> float:
        """g_f(T0) from the chemical exergy in the reference environment (Eq. 12)."""
        mu = self.env.chemical_potentials
        rest = self.x * mu[CO2] + self.y / 2.0 * mu[H2O] - self.o2_per_fuel * mu[O2]
        return float(self.chemical_exergy_j_per_mol + rest)

    @property
    def entropy_t0_j_per_mol_k(self) -> float:
        return (self.enthalpy_t0_j_per_mol - self.gibbs_t0_j_per_mol) / self.env.t0_k

    def _rise(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """h(T) - h(T0) and s°(T) - s°(T0) of the fuel, from scaled gaseous n-dodecane."""
        data = fuel_proxy_coefficients()
        t0 = np.asarray(self.env.t0_k)
        scale = (self.x + self.y) / _FUEL_PROXY_ATOMS
        h = R_GAS * t[..., None] * _h_rt(t, _coeffs_at(t, data))
        h0 = R_GAS * t0[..., None] * _h_rt(t0, _coeffs_at(t0, data))
        s = R_GAS * _s_r(t, _coeffs_at(t, data))
        s0 = R_GAS * _s_r(t0, _coeffs_at(t0, data))
        return scale * (h - h0)[..., 0], scale * (s - s0)[..., 0]

    def enthalpy_molar(self, t_k: ArrayLike) -> FloatArray:
        """h_f(T), J/mol."""
        t = _temperature(t_k)
        return self.enthalpy_t0_j_per_mol + self._rise(t)[0]

    def entropy_molar(self, t_k: ArrayLike) -> FloatArray:
        """s_f(T) at P°, J/(mol K)."""
        t = _temperature(t_k)
        return self.entropy_t0_j_per_mol_k + self._rise(t)[1]

    def gibbs_molar(self, t_k: ArrayLike) -> FloatArray:
        """g_f(T) = h_f(T) - T s_f(T), J/mol (the g_f of Table 1's combustion term)."""
        t = _temperature(t_k)
        dh, ds = self._rise(t)
        return self.enthalpy_t0_j_per_mol + dh - t * (self.entropy_t0_j_per_mol_k + ds)
