"""Fault injection: does some test fail when a law of the model is broken on purpose?

Every entry of :data:`FAULTS` breaks one law (a loss scaled by 10 %, a sign flipped, a
term dropped from a balance) by replacing one attribute, ``"module:Name.attribute"``,
with ``patch(original)``; ``tests`` lists the test files that should notice. For each
fault a fresh pytest process runs those files with the fault applied before collection
(this module is also the pytest plugin that applies it, chosen by ``EXMS_MUTANT``), in a
cache directory of its own, so that nothing the unbroken model cached and the fault would
change is reused: into it are copied only the unbroken run's genset maps when the patched
module is none of the files the maps' model version hashes, and its phased cycles when it
is none of the cycle's (each cache is keyed by the digest of those files, so the copy is
what the fault would build again). A fault's run stops at its first failing test. A fault
survives when every test still passes; the run fails if one does, or if the unbroken model
does not pass the same files first (a run of them, unless ``--unbroken-cache`` names the
cache of one that just passed).
Usage::

    python -m tests.mutants                 # every fault, two at a time
    python -m tests.mutants --list          # the faults and their test files
    python -m tests.mutants --unbroken-cache .exms_cache   # after a passing make test
    python -m tests.mutants motor-iron-loss-x1.1 battery-r0-x1.1 --jobs 1

To cover a new law, add a :class:`Fault` with a target, a patch (the helpers below build
the usual ones) and the test files that check that law; patch the name where the code
reads it (a function imported into another module is read there).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ENV_FAULT = "EXMS_MUTANT"
ENV_REPORT = "EXMS_MUTANT_REPORT"
ROOT = Path(__file__).resolve().parents[1]

Patch = Callable[[Any], Any]


@dataclass(frozen=True)
class Fault:
    """One injected fault: replace ``target`` by ``patch(original)``; ``tests`` should fail."""

    name: str
    target: str  # "package.module:Name.attribute"
    patch: Patch
    tests: tuple[str, ...]
    law: str  # the law it breaks, in a few words
    # run with numba's compilation off, so that a patched element function of the compiled
    # kernels is the one its callers call (their tests must be quick in plain Python)
    interpreted: bool = False


# --- patch builders ---------------------------------------------------------------------------
def scale_result(factor: float, item: int | str | None = None) -> Patch:
    """Multiply a function's result (or its tuple element / dict entry ``item``) by ``factor``."""

    def patch(original: Callable) -> Callable:
        @functools.wraps(original)
        def wrapper(*args, **kwargs):
            out = original(*args, **kwargs)
            if item is None:
                return out * factor
            if isinstance(out, dict):
                return {**out, item: out[item] * factor}
            parts = list(out)
            parts[item] = parts[item] * factor
            return type(out)(parts)

        return wrapper

    return patch


def scale_property(factor: float) -> Patch:
    def patch(original: property) -> property:
        return property(lambda self: original.fget(self) * factor, doc=original.__doc__)

    return patch


def scale_constant(factor: float) -> Patch:
    return lambda original: original * factor


def scale_after_init(attribute: str, factor: float) -> Patch:
    """Wrap ``__init__`` so that the instance attribute ``attribute`` comes out scaled."""

    def patch(original: Callable) -> Callable:
        @functools.wraps(original)
        def init(self, *args, **kwargs):
            original(self, *args, **kwargs)
            setattr(self, attribute, getattr(self, attribute) * factor)

        return init

    return patch


def set_after_init(attribute: str, value: Any) -> Patch:
    """Wrap ``__init__`` so that the instance attribute ``attribute`` comes out as ``value``."""

    def patch(original: Callable) -> Callable:
        @functools.wraps(original)
        def init(self, *args, **kwargs):
            original(self, *args, **kwargs)
            setattr(self, attribute, value)

        return init

    return patch


def rewrite_result(edit: Callable[[Any, tuple, dict], Any]) -> Patch:
    """Replace a method's result ``out`` by ``edit(out, args, kwargs)``."""

    def patch(original: Callable) -> Callable:
        @functools.wraps(original)
        def wrapper(*args, **kwargs):
            return edit(original(*args, **kwargs), args, kwargs)

        return wrapper

    return patch


def rewrite_arguments(edit: Callable[[tuple, dict], tuple[tuple, dict]]) -> Patch:
    """Call the original with the arguments ``edit(args, kwargs)`` returns."""

    def patch(original: Callable) -> Callable:
        @functools.wraps(original)
        def wrapper(*args, **kwargs):
            a, kw = edit(args, kwargs)
            return original(*a, **kw)

        return wrapper

    return patch


# --- the edits of the less regular faults -----------------------------------------------------
def _generator_dest_without_iron(out, args, kwargs):
    gen, point = args[0], args[1]
    t = np.asarray(args[2] if len(args) > 2 else kwargs["temp_k"], float)
    dest = -gen.t0_k * (np.asarray(point.p_loss_w) - np.asarray(point.p_iron_w)) / t
    return {**out, "x_dest_w": np.broadcast_to(dest, out["x_dest_w"].shape).copy()}


def _genset_dest_without_generator(out, args, kwargs):
    return dataclasses.replace(
        out, x_dest_genset_w=out.x_dest_genset_w + out.gen_exergy["x_dest_w"]
    )


def _genset_engine_at_electrical_power(args, kwargs):
    genset, gp, *rest = args
    torque = np.asarray(gp.p_elec_w) / np.asarray(gp.speed_rad_s)
    return (genset, dataclasses.replace(gp, torque_nm=torque), *rest), kwargs


def _exhaust_water_doubled(out, args, kwargs):
    from exms_gym.components.thermo import H2O

    engine = args[0]
    nu_i, _, nu_e = out
    nu_e = nu_e.copy()
    nu_e[..., H2O] += engine.fuel.y / 2.0
    return nu_i, nu_e / nu_e.sum(axis=-1, keepdims=True), nu_e


def _flow_exergy_without_chemical_part(out, args, kwargs):
    env, f = args[0], np.asarray(args[2], float)
    safe = np.where(f > 0.0, f, 1.0)
    chemical = np.sum(np.where(f > 0.0, f * np.log(safe / env.mole_fractions), 0.0), axis=-1)
    return out - 8.314462618 * env.t0_k * chemical


def _fuel_factor_misprint(original: property) -> property:
    # Eq. (12) read with x/y where it means y/x (the misprint the docstring names)
    return property(lambda self: 1.04224 + 0.011925 * self.x / self.y - 0.042 / self.x)


def _stage_cost_scaled(out, args, kwargs):
    # the backward pass's stage costs x1.1 where feasible (big-M cells left alone)
    from dp_benchmark.kernels import INFEASIBLE

    cost = np.where(out.t_cost < INFEASIBLE, out.t_cost * np.float32(1.1), out.t_cost)
    return dataclasses.replace(out, t_cost=cost.astype(np.float32))


def _powertrain_capacity_scaled(original: Callable) -> Callable:
    """``Powertrain.__init__`` whose kernels see a pack capacity 10 % larger than the
    battery component's (the fault no test caught before: the DP and the env use it)."""

    @functools.wraps(original)
    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        kp = self._kernel_params
        battery = kp.battery._replace(q_c=kp.battery.q_c * 1.1)
        self._kernel_params = kp._replace(battery=battery)
        self._packed = self._kernel_params.packed()

    return init


def _brake_rule_uncapped(original: Callable) -> Callable:
    # the brakes take any surplus, not at most the regenerative power
    def generator_power(p_req, p_batt, p_gen_min):
        p_gen = p_req - p_batt
        brake = max(p_gen_min - p_gen, 0.0)
        return p_gen + brake, brake

    return generator_power


def _bounds_without_regen(original: Callable) -> Callable:
    # the P_gen,min bound of Eq. (18) forgets what the brakes absorb in regeneration
    def p_batt_bounds(soc, t_c, p_req, dt, bp, gp, lo_v, lo_c, hi_v, hi_c):
        original(soc, t_c, p_req, dt, bp, gp, lo_v, lo_c, hi_v, hi_c)
        hi_v[2] = p_req - gp.p_gen_min_w

    return p_batt_bounds


def _soc_correction_sign(original: property) -> property:
    # the environment's terminal term charges a deficit as a credit
    def params(self):
        out = original.fget(self).copy()
        out[3] = -out[3]
        return out

    return property(params, doc=original.__doc__)


def _rise_at_no_load(args, kwargs):
    published, willans, load, fade = args
    return (published, willans, np.zeros_like(np.asarray(load, float)), fade), kwargs


def _published_fuel_x1_1(by_key):
    return {k: dataclasses.replace(m, fuel_g_h=tuple(1.1 * g for g in m.fuel_g_h))
            for k, m in by_key.items()}  # fmt: skip


def _negate(key: str) -> Patch:
    return rewrite_result(lambda out, a, kw: {**out, key: -out[key]})


ENGINE = "exms_gym.components.engine"
MOTOR = "exms_gym.components.motor"
BATTERY = "exms_gym.components.battery"
GENERATOR = "exms_gym.components.generator"
GENSET = "exms_gym.components.genset"
CIRCUIT = "exms_gym.components.induction_circuit"
THERMO = "exms_gym.components.thermo"
T_ENGINE = "tests/test_engine.py"
T_ENGINE_FL = "tests/test_engine_first_law.py"
T_MOTOR = "tests/test_motor.py"
T_BATTERY = "tests/test_battery.py"
T_GENERATOR = "tests/test_generator.py"
T_GENSET = "tests/test_genset.py"
T_MAPS = "tests/test_maps.py"
T_THERMO = "tests/test_thermo.py"
T_READINGS = "tests/test_readings.py"
T_LIGHT_LOAD = "tests/test_light_load_fuel.py"
PUBLISHED = "exms_gym.components.published_no_load"
T_DP = ("tests/test_dp_solver.py", "tests/test_dp_enumeration.py")
KERNELS = "exms_gym.kernels"
T_KERNELS = ("tests/test_kernels.py", "tests/test_powertrain.py")

FAULTS: tuple[Fault, ...] = (
    # traction motor
    Fault("motor-iron-loss-x1.1", f"{MOTOR}:TractionMotor.losses_w", scale_result(1.1, 1),
          (T_MOTOR,), "iron loss k_fe omega^1.5"),
    Fault("motor-copper-loss-x1.1", f"{MOTOR}:TractionMotor.losses_w", scale_result(1.1, 0),
          (T_MOTOR,), "copper loss k_cu tau^2"),
    Fault("motor-friction-loss-x1.1", f"{MOTOR}:TractionMotor.losses_w", scale_result(1.1, 2),
          (T_MOTOR,), "bearing and windage loss k_fr omega^2"),
    Fault("motor-heat-flow-x1.1", f"{MOTOR}:TractionMotor.heat_flow_w", scale_result(1.1),
          (T_MOTOR,), "motor heat transfer h (T0 - T)"),
    Fault("motor-thermal-capacity-x1.1", f"{MOTOR}:TractionMotor.temperature_rate_k_per_s",
          scale_result(1 / 1.1), (T_MOTOR,), "motor thermal capacity C"),
    Fault("motor-heat-exergy-sign", f"{MOTOR}:TractionMotor.exergy", _negate("x_heat_w"),
          (T_MOTOR,), "sign of the motor's heat exergy"),
    # battery
    Fault("battery-r0-x1.1", f"{BATTERY}:BatteryPack.r0_cell_ohm", scale_result(1.1),
          (T_BATTERY,), "cell resistance R0(SOC)"),
    Fault("battery-capacity-x1.1", f"{BATTERY}:BatteryPack.__init__",
          scale_after_init("capacity_c", 1.1), (T_BATTERY,), "pack capacity Q_batt"),
    Fault("battery-heat-flow-x1.1", f"{BATTERY}:BatteryPack.cell_heat_flow_w",
          scale_result(1.1), (T_BATTERY,), "cell heat transfer h (T0 - T)"),
    Fault("battery-heat-exergy-sign", f"{BATTERY}:BatteryPack.exergy", _negate("x_heat_w"),
          (T_BATTERY,), "sign of the pack's heat exergy"),
    Fault("battery-dest-x1.1", f"{BATTERY}:BatteryPack.exergy", scale_result(1.1, "x_dest_w"),
          (T_BATTERY,), "pack exergy destruction T0 S_gen"),
    # generator
    Fault("generator-rotor-resistance-x1.1", f"{GENERATOR}:InductionGenerator.resistances_ohm",
          scale_result(1.1, 1), (T_GENERATOR,), "rotor resistance R2"),
    Fault("generator-heat-exergy-sign", f"{GENERATOR}:InductionGenerator.exergy",
          _negate("x_heat_w"), (T_GENERATOR,), "sign of the generator's heat exergy"),
    Fault("generator-dest-without-iron", f"{GENERATOR}:InductionGenerator.exergy",
          rewrite_result(_generator_dest_without_iron), (T_GENERATOR,),
          "iron loss in the generator's exergy destruction"),
    Fault("generator-heat-transfer-x1.1", f"{GENERATOR}:InductionGenerator.__init__",
          scale_after_init("h", 1.1), (T_GENERATOR,), "generator heat-transfer coefficient"),
    Fault("generator-thermal-capacity-x1.1", f"{GENERATOR}:InductionGenerator.__init__",
          scale_after_init("c_th", 1.1), (T_GENERATOR,), "generator thermal capacity"),
    Fault("generator-friction-x1.1", f"{GENERATOR}:InductionGenerator.friction_power_w",
          scale_result(1.1), (T_GENERATOR, T_READINGS), "generator friction c_fric omega^2"),
    Fault("generator-friction-law-ignored", f"{GENERATOR}:InductionGenerator.__init__",
          set_after_init("viscous", True), (T_READINGS,), "friction_law: text"),
    Fault("generator-eq11-ignored", f"{GENERATOR}:InductionGenerator.__init__",
          set_after_init("iron_destroyed", True), (T_READINGS,), "destruction_terms: eq11"),
    Fault("generator-reactances-ignored", f"{CIRCUIT}:EquivalentCircuit.__init__",
          set_after_init("constant_x", False), (T_READINGS,), "reactances: constant"),
    Fault("genset-second-law-filter-off", f"{GENSET}:Genset.__init__",
          set_after_init("second_law_filter", False), (T_READINGS,),
          "positive_x_others: infeasible"),
    # engine and thermo
    Fault("engine-wall-heat-x1.1", f"{ENGINE}_cycle:WOSCHNI_C", scale_constant(1.1), (T_ENGINE,),
          "Woschni wall heat"),
    Fault("engine-friction-x1.1", f"{ENGINE}:DieselEngine.friction_power_w", scale_result(1.1),
          (T_ENGINE,), "FMEP friction power"),
    Fault("first-law-wall-heat-x1.1", f"{ENGINE}_first_law:WOSCHNI_C", scale_constant(1.1),
          (T_ENGINE_FL,), "Woschni wall heat of the first-law cycle (the default engine)"),
    Fault("first-law-fuel-factor-x1.1", f"{ENGINE}_first_law:FirstLawMap.lookup",
          scale_result(1.1, "fuel_factor"), (T_ENGINE_FL,),
          "the phased cycle's fuel: the work it delivers is the Willans line's"),
    Fault("light-load-fade-ignored", f"{PUBLISHED}:light_load_rise_w",
          rewrite_arguments(_rise_at_no_load), (T_LIGHT_LOAD,),
          "the light-load lift fades to nothing at light_load_fade"),
    Fault("light-load-fuel-x1.1", f"{ENGINE}:BY_KEY", _published_fuel_x1_1, (T_LIGHT_LOAD,),
          "the lift reaches the published no-load fuel"),
    Fault("engine-exhaust-water-doubled", f"{ENGINE}:DieselEngine._exhaust_moles",
          rewrite_result(_exhaust_water_doubled), (T_ENGINE,), "exhaust composition"),
    Fault("flow-exergy-without-chemical-part", f"{THERMO}:ReferenceEnvironment.flow_exergy_molar",
          rewrite_result(_flow_exergy_without_chemical_part), (T_THERMO, T_ENGINE),
          "chemical part of the stream exergy"),
    Fault("fuel-exergy-factor-misprint", f"{THERMO}:Fuel.exergy_factor", _fuel_factor_misprint,
          (T_THERMO, T_ENGINE), "Eq. (12) fuel exergy factor"),
    Fault("fuel-exergy-factor-x1.01", f"{THERMO}:Fuel.exergy_factor", scale_property(1.01),
          (T_THERMO, T_ENGINE), "Eq. (12) fuel exergy factor"),
    # genset
    Fault("genset-dest-without-generator", f"{GENSET}:Genset._combine",
          rewrite_result(_genset_dest_without_generator), (T_GENSET, T_MAPS),
          "generator's share of the genset's exergy destruction"),
    Fault("genset-engine-at-electrical-power", f"{GENSET}:Genset._combine",
          rewrite_arguments(_genset_engine_at_electrical_power), (T_GENSET, T_MAPS),
          "P_eng = P_mech,gen (the generator's losses)"),
    Fault("maps-line-on-the-wrong-cost", "exms_gym.maps:COST_COLUMN",
          lambda c: {**c, "exergy_destruction": c["heat_exergy"]}, (T_MAPS,),
          "each operating line minimizes its own objective"),
    # the powertrain's kernels (interpreted: the patched function is what the callers call)
    Fault("powertrain-capacity-x1.1", "exms_gym.powertrain:Powertrain.__init__",
          _powertrain_capacity_scaled, T_KERNELS, "Q_batt as the DP and the env see it"),
    Fault("kernel-soc-step-sign", f"{KERNELS}:soc_step",
          lambda f: lambda soc, i, dt, q: soc + i * dt / q, T_KERNELS,
          "Eq. (17), SOC falls while discharging", interpreted=True),
    Fault("kernel-pack-power-without-r0", f"{KERNELS}:pack_power",
          lambda f: lambda ocv, r0, i: ocv * i, T_KERNELS, "Eq. (5), the ohmic loss",
          interpreted=True),
    Fault("kernel-t-gen-step-heat-sign", f"{KERNELS}:t_gen_step",
          lambda f: lambda t, loss, dt, h, c, t_amb: t + dt * (h * (t - t_amb) + loss) / c,
          T_KERNELS, "Eq. (17), the generator sheds heat to T0", interpreted=True),
    Fault("kernel-brake-rule-uncapped", f"{KERNELS}:generator_power", _brake_rule_uncapped,
          T_KERNELS, "the brakes absorb at most the regeneration", interpreted=True),
    Fault("kernel-bounds-without-regen", f"{KERNELS}:p_batt_bounds", _bounds_without_regen,
          T_KERNELS, "Eq. (18)'s P_gen,min bound with the brakes", interpreted=True),
    Fault("kernel-soc-codes-swapped", f"{KERNELS}:SOC_LOW", lambda c: 4, T_KERNELS,
          "the reason code of the SOC window", interpreted=True),
    # the environment
    Fault("env-terminal-term-sign", "exms_gym.soc_correction:SocCorrection.params",
          _soc_correction_sign, ("tests/test_env.py",), "the env's charge-sustaining term"),
    Fault("env-action-map-offset", "exms_gym.actions:ActionMap.p_gen",
          lambda f: lambda self, a: f(self, a) + 1e3, ("tests/test_policies.py",),
          "the action map and its inverse"),
    # DP solver
    Fault("dp-forward-interpolation-flipped", "dp_benchmark.forward:interp_cost_to_go",
          rewrite_arguments(lambda a, kw: ((a[0], a[1], 1.0 - a[2], a[3], 1.0 - a[4]), kw)),
          T_DP, "bilinear weights of the cost-to-go in the forward pass"),
    Fault("dp-backward-stage-cost-x1.1", "dp_benchmark.backward:temp_tables",
          rewrite_result(_stage_cost_scaled), T_DP, "the running cost in the Bellman step"),
    Fault("dp-no-terminal-penalty", "dp_benchmark.backward:terminal_cost",
          scale_result(0.0), T_DP, "the terminal SOC window in the cost-to-go"),
)  # fmt: skip


def fault(name: str) -> Fault:
    for f in FAULTS:
        if f.name == name:
            return f
    raise KeyError(f"no fault {name!r}; known: {', '.join(f.name for f in FAULTS)}")


def apply(f: Fault) -> None:
    """Replace ``f.target`` by ``f.patch(original)`` (for the rest of the process)."""
    module_name, _, path = f.target.partition(":")
    owner: Any = importlib.import_module(module_name)
    *parents, attribute = path.split(".")
    for name in parents:
        owner = getattr(owner, name)
    original = vars(owner)[attribute] if isinstance(owner, type) else getattr(owner, attribute)
    setattr(owner, attribute, f.patch(original))


# --- the pytest plugin (active in the child processes) ---------------------------------------
def pytest_configure(config) -> None:
    name = os.environ.get(ENV_FAULT)
    if not name:
        return
    apply(fault(name))
    # a broken law fails many examples: report the first, do not shrink it
    from hypothesis import Phase, settings

    settings.register_profile(
        "mutant", derandomize=True, deadline=None, database=None,
        phases=(Phase.explicit, Phase.reuse, Phase.generate),
    )  # fmt: skip
    settings.load_profile("mutant")


_failures: list[str] = []


def pytest_runtest_logreport(report) -> None:
    if report.failed and os.environ.get(ENV_REPORT):
        _failures.append(report.nodeid)


def pytest_sessionfinish(session, exitstatus) -> None:
    path = os.environ.get(ENV_REPORT)
    if path:
        Path(path).write_text(json.dumps({"failed": sorted(set(_failures))}))


# --- the driver ---------------------------------------------------------------------------------
@dataclass
class Outcome:
    fault: Fault
    status: str  # "caught", "SURVIVED", "error"
    failed: list[str]
    seconds: float
    tail: str = ""


def run_pytest(files: tuple[str, ...], name: str | None, workdir: Path,
               interpreted: bool = False, options: tuple[str, ...] = ()) -> tuple[int, list, str]:  # fmt: skip
    env = dict(os.environ)
    env.pop(ENV_FAULT, None)
    if name:
        env[ENV_FAULT] = name
    if interpreted:
        env["NUMBA_DISABLE_JIT"] = "1"
    env["EXMS_CACHE_DIR"] = str(workdir / "cache")
    report = workdir / "report.json"
    env[ENV_REPORT] = str(report)
    cmd = [sys.executable, "-m", "pytest", "-q", "--no-header", "-p", "no:cacheprovider",
           "-p", "tests.mutants", *options, *files]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    failed = json.loads(report.read_text())["failed"] if report.is_file() else []
    return proc.returncode, failed, (proc.stdout + proc.stderr)[-3000:]


def unreachable_caches(f: Fault) -> tuple[str, ...]:
    """The cache files (glob patterns) whose content ``f`` cannot change: the genset maps
    when the patched module is none of the files their model version hashes, the phased
    cycle when it is none of the cycle's. Each cache is keyed by the digest of its files,
    so the unbroken run's entry is the one the fault would build again."""
    from exms_gym import maps
    from exms_gym.components import engine_first_law

    root = Path(maps.__file__).resolve().parent
    module = importlib.import_module(f.target.partition(":")[0])
    patched = Path(str(module.__file__)).resolve()
    keyed = {
        "genset_maps_*.npz": [root / rel for rel in maps._MODEL_SOURCES],
        "first_law_*.npz": [root / "components" / n for n in engine_first_law.CYCLE_SOURCES],
    }
    return tuple(pattern for pattern, files in keyed.items() if patched not in files)


def run_fault(f: Fault, base: Path, unbroken_cache: Path) -> Outcome:
    start = time.perf_counter()
    workdir = Path(tempfile.mkdtemp(prefix=f"{f.name}-", dir=base))
    (workdir / "cache").mkdir()
    for pattern in unreachable_caches(f):
        for file in unbroken_cache.glob(pattern):
            shutil.copy2(file, workdir / "cache" / file.name)
    rc, failed, tail = run_pytest(f.tests, f.name, workdir, f.interpreted, ("--maxfail=1",))
    status = "caught" if rc == 1 and failed else ("SURVIVED" if rc == 0 else "error")
    return Outcome(f, status, failed, time.perf_counter() - start, tail)


def _spread(jobs: int) -> tuple[str, ...]:
    """pytest-xdist's options that run the unbroken model's files on ``jobs`` processes."""
    return ("-n", str(jobs), "--dist", "loadfile") if jobs > 1 else ()


def _by_test(node_ids: list[str]) -> list[tuple[str, int]]:
    """Failing tests as ``file::name`` with their parametrizations counted together."""
    counts: dict[str, int] = {}
    for node in node_ids:
        key = node.split("[", 1)[0].removeprefix("tests/")
        counts[key] = counts.get(key, 0) + 1
    return sorted(counts.items())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("faults", nargs="*", help="fault names (default: all)")
    parser.add_argument("--jobs", type=int, default=2, help="faults run at once")
    parser.add_argument("--list", action="store_true", help="list the faults and stop")
    parser.add_argument(
        "--unbroken-cache", type=Path, metavar="DIR",
        help="skip the unbroken run: DIR is the cache of a run in which these test files "
        "have just passed unbroken (CI gives the one its make test leaves)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    chosen = [fault(n) for n in args.faults] if args.faults else list(FAULTS)
    if args.list:
        for f in chosen:
            print(f"{f.name:40s} {f.target}  [{', '.join(f.tests)}]  {f.law}")
        return 0
    start = time.perf_counter()
    files = tuple(sorted({t for f in chosen for t in f.tests}))
    with tempfile.TemporaryDirectory(prefix="exms-mutants-") as tmp:
        base = Path(tmp)
        if args.unbroken_cache is not None:
            unbroken = args.unbroken_cache
            if not unbroken.is_dir():
                print(f"--unbroken-cache {unbroken}: no such folder")
                return 2
            print(f"baseline: taken as passed, with its cache {unbroken}")
        else:
            workdir = Path(tempfile.mkdtemp(prefix="unbroken-", dir=base))
            rc, failed, tail = run_pytest(files, None, workdir, options=_spread(args.jobs))
            if rc != 0:
                print(tail)
                print(f"the unbroken model fails {len(failed)} test(s) of {files}: fix that first")
                return 2
            print(f"baseline: {len(files)} test files pass ({time.perf_counter() - start:.0f} s)")
            unbroken = workdir / "cache"
        with ThreadPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
            outcomes = list(pool.map(lambda f: run_fault(f, base, unbroken), chosen))
    for o in outcomes:
        print(f"{o.fault.name}: {o.status}, {o.seconds:.0f} s ({o.fault.target})")
        for test, count in _by_test(o.failed):
            print(f"    {test}" + (f" x{count}" if count > 1 else ""))
        if o.status == "error":
            print(o.tail)
    bad = [o for o in outcomes if o.status != "caught"]
    total = time.perf_counter() - start
    print(f"{len(outcomes) - len(bad)} of {len(outcomes)} faults caught in {total:.0f} s")
    for o in bad:
        print(f"  {o.status}: {o.fault.name} ({o.fault.law}; {o.fault.target})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
