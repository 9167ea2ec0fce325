# The M-ATV with the Seiliger trace in the engine's cylinder (docs/modelling.md §6.8) instead
# of the default's first-law cycle (§6.11), as an overlay over the default profile m_atv:
# an air-standard Seiliger cycle resolved over crank angle, with its Woschni wall heat
# integrated over the trace but not taken from its gas, and the exhaust the first-law
# residual. It was the default until the first-law cycle replaced it; m_atv-paper is built
# on it. Every other value is m_atv's. Pick it with --vehicle m_atv-seiliger (command line)
# or load_vehicle("m_atv-seiliger").
base: m_atv

engine:
  cycle_model: {value: seiliger, source: "docs/modelling.md §6.8: an air-standard Seiliger cycle (Wahlstrom & Eriksson, Proc. IMechE D 225(7), 2011) resolved over crank angle, Woschni's wall heat integrated over it"}
  burn_duration_deg: {value: null, source: "docs/modelling.md §6.8: the trace releases its heat by the constant-volume fraction, with no burn duration"}
  light_load_fuel: {value: null, source: "docs/modelling.md §6.12: the trace keeps the Willans line's light-load fuel, as it had when it was the default"}
  light_load_fade: {value: null, source: "docs/modelling.md §6.12: no lift, so no fade"}
  woschni_scale: {value: 1.2, source: "Calibrated (docs/modelling.md §6.10): multiplier on Woschni's 3.26 (crank-resolved Seiliger cycle, with the combustion term) giving wall heat 18.6 % of fuel power and exhaust 840 K at rated power, 1.7 kW heat exergy at idle"}
