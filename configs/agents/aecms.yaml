# Adaptive ECMS (agents/policies/ecms.py), per objective: the equivalence factor
#   s(t) = s0 + kp (SOC0 - SOC) + ki_per_s * integral of (SOC0 - SOC) dt,
# and, within t_margin_k of T_gen,max, the generator's losses priced at
#   kappa_heat ((T_gen - T_gen,max)/t_margin_k + 1)^2
# joules of genset electricity per joule, a share heat_carry of the rise it brings to the
# genset's best rate carried over to the battery's price.
# Written by `exms tune-aecms` (agents/aecms_tuning.py, whose docstring states the three
# stages and their criteria); rerun it after a change of the vehicle or the maps.
# Tuned once and run unchanged on every mission.
objectives:
  fuel:
    s0: {value: 0.9645, source: "docs/modelling.md §10.5, exms tune-aecms stage 1: ECMS bisection on munson-slope"}
    kp: {value: 2.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 2: grid kp x ki on munson-slope from s0 x 0.9, 1, 1.1, least worst-case SOC-corrected cost within 0.015 of SOC0"}
    ki_per_s: {value: 0.005, source: "docs/modelling.md §10.5, exms tune-aecms stage 2: grid kp x ki on munson-slope from s0 x 0.9, 1, 1.1, least worst-case SOC-corrected cost within 0.015 of SOC0"}
    kappa_heat: {value: 0.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
    t_margin_k: {value: 10.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
    heat_carry: {value: 0.5, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
  exergy_destruction:
    s0: {value: 0.8821, source: "docs/modelling.md §10.5, exms tune-aecms stage 1: ECMS bisection on munson-slope"}
    kp: {value: 2.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 2: grid kp x ki on munson-slope from s0 x 0.9, 1, 1.1, least worst-case SOC-corrected cost within 0.015 of SOC0"}
    ki_per_s: {value: 0.005, source: "docs/modelling.md §10.5, exms tune-aecms stage 2: grid kp x ki on munson-slope from s0 x 0.9, 1, 1.1, least worst-case SOC-corrected cost within 0.015 of SOC0"}
    kappa_heat: {value: 0.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
    t_margin_k: {value: 10.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
    heat_carry: {value: 0.5, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
  heat_exergy:
    s0: {value: 0.903, source: "docs/modelling.md §10.5, exms tune-aecms stage 1: ECMS bisection on munson-slope"}
    kp: {value: 2.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 2: grid kp x ki on munson-slope from s0 x 0.9, 1, 1.1, least worst-case SOC-corrected cost within 0.015 of SOC0"}
    ki_per_s: {value: 0.005, source: "docs/modelling.md §10.5, exms tune-aecms stage 2: grid kp x ki on munson-slope from s0 x 0.9, 1, 1.1, least worst-case SOC-corrected cost within 0.015 of SOC0"}
    kappa_heat: {value: 0.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
    t_margin_k: {value: 10.0, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
    heat_carry: {value: 0.5, source: "docs/modelling.md §10.5, exms tune-aecms stage 3: grid kappa_heat x t_margin_k x heat_carry on munson-slope, munson-slope-aux40, random-1, random-2, random-3, random-4, random-5, random-6, random-7, random-8; fewest infeasible steps, then least SOC-corrected cost; the term off (t_margin_k and heat_carry then unused)"}
