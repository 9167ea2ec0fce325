# The M-ATV with the single-zone first-law cycle in the engine's cylinder (docs/modelling.md
# §6.11), as an overlay over the default profile m_atv. The cycle loses its Woschni wall
# heat and delivers the Willans line's work; where it cannot (below 1,200 rpm, where the
# line is extrapolated), the fuel is raised until it does. Every other value is m_atv's.
# Pick it with --vehicle m_atv-first-law (command line) or load_vehicle("m_atv-first-law").
base: m_atv

engine:
  cycle_model: {value: first_law, source: "docs/modelling.md §6.11: a single-zone first-law cycle (Wiebe heat release, Woschni wall heat taken from the gas, explicit residual gas) phased point by point to the Willans work"}
  burn_duration_deg: {value: 40.0, source: "docs/modelling.md §6.11: Wiebe burn duration (Heywood, ICE Fundamentals, §9.2.1: a = 6.908, m = 2), the middle of the 20-60 deg measured there"}
  woschni_scale: {value: 2.0, source: "Calibrated (docs/modelling.md §6.11): the largest multiplier on Woschni's 3.26 at which the first-law cycle delivers the Willans work over the map's measured 1,200-2,100 rpm range (least margin 0.3 %, at 1,200 rpm and full load); wall heat 15.2 % of fuel power at rated power"}
