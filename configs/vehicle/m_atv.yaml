# Series hybrid M-ATV (mine-resistant ambush-protected all-terrain vehicle).
# Every leaf is {value, source}. SI units unless the key names another unit.
# "Paper" is Pozzato, Tang, Onori et al., "Exergy management strategies for hybrid
# electric ground vehicles: a dynamic programming solution", J. Dyn. Sys. Meas. Control
# (ASME), DOI 10.1115/1.4063610. "docs/modelling.md §N" cites the project's account of the
# modelling choices where the paper is silent or ambiguous.

reference:
  t0_c: {value: 25.0, source: "Paper §2.1"}
  p0_bar: {value: 1.0, source: "Paper §2.1"}
  mole_fraction_n2: {value: 0.7567, source: "docs/modelling.md §1.3: standard reference environment (Moran & Shapiro; Szargut)"}
  mole_fraction_o2: {value: 0.2035, source: "docs/modelling.md §1.3: standard reference environment (Moran & Shapiro; Szargut)"}
  mole_fraction_h2o: {value: 0.0312, source: "docs/modelling.md §1.3: standard reference environment (Moran & Shapiro; Szargut)"}
  mole_fraction_co2: {value: 0.0003, source: "docs/modelling.md §1.3: standard reference environment (Moran & Shapiro; Szargut)"}

vehicle:
  mass_kg: {value: 13430.0, source: "Paper Table 2"}
  gravity_m_per_s2: {value: 9.81, source: "Paper Table 2"}
  air_density_kg_per_m3: {value: 1.2, source: "Paper Table 2"}
  wheel_radius_m: {value: 0.59, source: "Paper Table 2 (ref. [44])"}
  rolling_resistance_coeff: {value: 0.01, source: "Paper Table 2 (ref. [44])"}
  drag_coeff: {value: 0.7, source: "Paper Table 2 (ref. [44])"}
  frontal_area_m2: {value: 5.72, source: "Paper Table 2 (ref. [44])"}
  gearbox_efficiency: {value: 1.0, source: "Paper Table 2 and §2 (ideal gearbox and converters)"}
  top_speed_kmh: {value: 105.0, source: "docs/modelling.md §2: M-ATV top speed, about 65 mph (manufacturer data)"}

motor:
  count: {value: 4, source: "Paper §2 (four in-hub IPMSM)"}
  rated_power_w: {value: 95000.0, source: "Paper §2"}
  max_torque_nm: {value: 450.0, source: "docs/modelling.md §3: 95 kW at a 2,000 rpm base speed"}
  max_speed_rpm: {value: 6000.0, source: "docs/modelling.md §3: in-hub IPMSM top speed; sets the hub reduction"}
  copper_loss_w_per_nm2: {value: 0.0381, source: "docs/modelling.md §3.2: least-squares fit (exms_gym.components.motor_fit) to the large-motor efficiency curve of NREL FASTSim 2.1.5 (fastsim/parameters.py, 95 % peak; Apache License 2.0), RMS error 2.3 points"}
  iron_loss_w_per_rad_s_1p5: {value: 0.106, source: "docs/modelling.md §3.2: same fit; iron share 1.0/1.3 of the no-load loss at the base speed (our choice)"}
  friction_loss_w_per_rad2_s2: {value: 0.00219, source: "docs/modelling.md §3.2: same fit; friction share 0.3/1.3 of the no-load loss at the base speed (our choice)"}
  thermal_capacity_j_per_k: {value: 29126.0, source: "Paper Table 2 (ref. [22])"}
  heat_transfer_coeff_w_per_k: {value: 54.64, source: "Paper Table 2 (ref. [22])"}

battery:
  n_series: {value: 124, source: "Paper §2.4, Table 2"}
  n_parallel: {value: 5, source: "Paper §2.4, Table 2"}
  cell_capacity_ah: {value: 4.85, source: "Paper Table 2; LG Chem INR21700-M50 (ref. [31])"}
  cell_thermal_capacity_j_per_k: {value: 156.4, source: "Paper Table 2 (ref. [31])"}
  cell_heat_transfer_coeff_w_per_k: {value: 0.2085, source: "Paper Table 2 (ref. [31])"}
  soc_min: {value: 0.4, source: "docs/modelling.md §4"}
  soc_max: {value: 0.8, source: "docs/modelling.md §4"}
  soc_initial: {value: 0.6, source: "docs/modelling.md §4 (start and end at 0.6)"}
  soc_final_tolerance: {value: 0.001, source: "docs/modelling.md §9: charge-sustaining tolerance |SOC_f - SOC_0|"}
  max_discharge_c_rate: {value: 6.0, source: "docs/modelling.md §4 (the paper's Fig. 21 shows about -60 kW)"}
  max_charge_c_rate: {value: 6.0, source: "docs/modelling.md §4"}
  electrical_temperature_c: {value: 25.0, source: "docs/modelling.md §4: OCV and R0 taken at 25 C in the dynamics, as the paper's 1C/C20 data at 25 C; the cell temperature (Eq. 6) is tracked for exergy"}
  ocv_model: {value: "chen2020", source: "Chen et al., J. Electrochem. Soc. 167 (2020) 080534: LG M50 electrode OCP fits"}
  stoich_neg_soc0: {value: 0.0279, source: "Chen et al. 2020, Table VII (graphite-SiOx, 0 % SOC)"}
  stoich_neg_soc100: {value: 0.9014, source: "Chen et al. 2020, Table VII (graphite-SiOx, 100 % SOC)"}
  stoich_pos_soc0: {value: 0.9084, source: "Chen et al. 2020, Table VII (NMC811, 0 % SOC)"}
  stoich_pos_soc100: {value: 0.2661, source: "Chen et al. 2020, Table VII (NMC811, 100 % SOC)"}
  entropic_coeff_v_per_k: {value: -0.0001, source: "docs/modelling.md §4: mean dOCV/dT of NMC811/graphite cells, order -0.1 mV/K (O'Regan et al., Electrochim. Acta 425 (2022) 140700)"}
  r0_soc: {value: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0], source: "docs/modelling.md §4.4: SOC breakpoints of the R0 table"}
  r0_cell_ohm: {value: [0.060, 0.040, 0.031, 0.027, 0.025, 0.024, 0.023, 0.023, 0.022, 0.022, 0.023], source: "docs/modelling.md §4: shape of the paper's Fig. 2 (1C pulse, 25 C, LG M50), 20-30 mOhm at mid SOC, rising at low SOC"}

generator:
  rated_power_w: {value: 268000.0, source: "Paper §2"}
  nominal_frequency_hz: {value: 60.0, source: "Paper Table 2 (ref. [45])"}
  nominal_line_voltage_v: {value: 460.0, source: "Paper Table 2 (ref. [45])"}
  poles: {value: 4, source: "Paper Table 2 (ref. [45])"}
  r1_ohm: {value: 0.0088, source: "Paper Table 2 (ref. [45])"}
  r2_ohm: {value: 0.0383, source: "Paper Table 2 (ref. [45])"}
  rc_ohm: {value: 100.0, source: "Paper Table 2 and Appendix A (assumed)"}
  x1_ohm: {value: 0.0431, source: "Paper Table 2 (ref. [45]), at the nominal frequency"}
  x2_ohm: {value: 0.0431, source: "Paper Table 2 (ref. [45]), at the nominal frequency"}
  xm_ohm: {value: 2.0358, source: "Paper Table 2 (ref. [45]), at the nominal frequency"}
  copper_temp_coeff_per_k: {value: 0.00393, source: "docs/modelling.md §5 (copper)"}
  friction_coeff_nms: {value: 0.06346, source: "Paper Table 2 (ref. [46]); read as viscous torque c*omega, P = c*omega^2 (docs/modelling.md §5)"}
  thermal_capacity_j_per_k: {value: 759900.0, source: "docs/modelling.md §5.5: m c_p with m = 1,700 kg, the Motive Delphi series catalogue's 355M-4 (250 kW, 4 poles, 400 V 50 Hz; the smallest 4-pole frame whose rated torque, 1,608 N m, carries 268 kW at 1,800 rpm), and c_p = 447 J/(kg K), iron (Incropera & DeWitt, Fundamentals of Heat and Mass Transfer, Table A.1)"}
  heat_transfer_coeff_w_per_k: {value: 54.64, source: "Paper Table 2 (ref. [22])"}
  t_max_c: {value: 130.0, source: "Paper §3.2 (insulation class B)"}
  friction_law: {value: viscous, source: "docs/modelling.md §11.1: Table 2's unit N m s read as a viscous torque c*omega, P_fric = c*omega^2 (text: App. A's P_fric = c*omega)"}
  reactances: {value: scaled, source: "docs/modelling.md §11.2: inductive reactances scale with the stator frequency, X = X_nom*f/f_nom, Table 2 giving them at f_nom (constant: Table 2's values at every frequency)"}
  destruction_terms: {value: with_iron, source: "docs/modelling.md §11.3: X_dest,gen = -T0 (P_SCL + P_RCL + P_iron + P_fric)/T, so that the generator's exergy balance closes with Eq. 10 (eq11: Eq. 11 as printed, without P_iron)"}

engine:
  rated_power_w: {value: 260000.0, source: "Paper §2"}
  n_cylinders: {value: 6, source: "docs/modelling.md §6"}
  bore_m: {value: 0.125, source: "docs/modelling.md §6: 10.0 L heavy-duty six"}
  stroke_m: {value: 0.136, source: "docs/modelling.md §6: 10.0 L heavy-duty six"}
  conrod_m: {value: 0.220, source: "docs/modelling.md §6: connecting rod length"}
  compression_ratio: {value: 17.0, source: "docs/modelling.md §6: typical heavy-duty diesel"}
  speed_min_rpm: {value: 800.0, source: "docs/modelling.md §6"}
  speed_max_rpm: {value: 2100.0, source: "docs/modelling.md §6"}
  full_load_speed_rpm: {value: [800.0, 1000.0, 1200.0, 1500.0, 1800.0, 2100.0], source: "docs/modelling.md §6: full-load curve of a 260 kW, 10 L diesel"}
  full_load_torque_nm: {value: [1000.0, 1350.0, 1550.0, 1550.0, 1379.0, 1182.0], source: "docs/modelling.md §6: 1,550 N m peak torque, 260 kW from 1,800 to 2,100 rpm"}
  willans_speed_rpm: {value: [1200.0, 1500.0, 1800.0, 2100.0], source: "docs/modelling.md §6 (Willans fit to a 10 L, 261 kW diesel map)"}
  willans_efficiency: {value: [0.444, 0.454, 0.456, 0.458], source: "docs/modelling.md §6 (Willans e(omega))"}
  fmep_c1_kpa: {value: 11.84, source: "docs/modelling.md §6: NNLS fit of Table 1's FMEP to the Willans P0 = 7.0, 12.6, 16.1, 21.2 kW at 1200-2100 rpm (friction and pumping)"}
  fmep_c2_kpa_s: {value: 0.5092, source: "docs/modelling.md §6: same fit (per rad/s)"}
  fmep_c3_kpa_s2_per_m2: {value: 0.0, source: "docs/modelling.md §6: same fit (the quadratic term came out zero)"}
  lhv_j_per_kg: {value: 43.0e+6, source: "docs/modelling.md §6 (diesel)"}
  fuel_carbon_atoms: {value: 12, source: "docs/modelling.md §6 (diesel surrogate C12H23)"}
  fuel_hydrogen_atoms: {value: 23, source: "docs/modelling.md §6 (diesel surrogate C12H23)"}
  volumetric_efficiency: {value: 0.90, source: "docs/modelling.md §6: turbocharged diesel"}
  boost_pressure_ratio_max: {value: 2.6, source: "docs/modelling.md §6: boost at full load, calibrated to lambda 1.4-1.8"}
  boost_load_exponent: {value: 1.5, source: "Calibrated (docs/modelling.md §6.10): boost ratio rise ~ (fuel per cycle / full-load maximum)^k, calibrated to lambda 1.4-1.8 along the full-load curve"}
  intake_temp_full_load_k: {value: 325.0, source: "docs/modelling.md §6: after the intercooler at full load"}
  constant_volume_fraction: {value: 0.5, source: "Calibrated: share of the Seiliger cycle's heat release at constant volume (Wahlstrom & Eriksson 2011), set with wall_temp_k and woschni_scale so that wall heat is about 19 % of fuel power at rated power while X_others <= 0 at idle"}
  polytropic_compression: {value: 1.35, source: "docs/modelling.md §6: Seiliger cycle (Wahlstrom & Eriksson 2011)"}
  polytropic_expansion: {value: 1.30, source: "docs/modelling.md §6: Seiliger cycle (Wahlstrom & Eriksson 2011)"}
  wall_temp_k: {value: 570.0, source: "Calibrated (docs/modelling.md §6.10): effective wall temperature seen by the gas, weighted to TDC where piston crown and fire deck (about 500-650 K in heavy-duty diesels) take most of the heat; it sets the idle wall heat, bounded by X_others <= 0 (exergy budget of the Willans idle fuel)"}
  woschni_combustion_coeff_m_per_s_k: {value: 3.24e-3, source: "Woschni 1967 (Heywood, ICE Fundamentals, §12.4): combustion-induced gas velocity C2 (V_d T_r/(p_r V_r))(p - p_mot), combustion and expansion"}
  woschni_scale: {value: 2.0, source: "Calibrated (docs/modelling.md §6.11): the largest multiplier on Woschni's 3.26 at which the first-law cycle delivers the Willans work over the map's measured 1,200-2,100 rpm range (least margin 0.3 %, at 1,200 rpm and full load); wall heat 15.2 % of fuel power and exhaust 887 K at rated power"}
  cycle_model: {value: first_law, source: "docs/modelling.md §6.11: a single-zone first-law cycle (Wiebe heat release, Woschni wall heat taken from the gas, explicit residual gas) phased point by point to the Willans work; the Seiliger trace of §6.8 is the profile m_atv-seiliger"}
  burn_duration_deg: {value: 40.0, source: "docs/modelling.md §6.11: Wiebe burn duration (Heywood, ICE Fundamentals, §9.2.1: a = 6.908, m = 2), the middle of the 20-60 deg measured there"}
  light_load_fuel: {value: vecto_6_9l, source: "docs/modelling.md §6.11, §6.12: the Willans line lifted towards no load to the no-load fuel of VECTO's generic 175kW 6.8l engine (European Commission, TU Graz; EUPL 1.2), scaled to the displacement at equal mean effective pressure: the lower of the two published maps, which the engine without the lift lies 10-22 % below at every speed"}
  light_load_fade: {value: 0.07, source: "docs/modelling.md §6.12: a parameter of the reading, not a calibrated constant: the map's rows at 0 and 96 N m set the fade at 3-9 % of full-load torque, of which the quadratic fade admits 4.65 % and more; 7 % is the middle of 4.65-9 %, and the sensitivity study (§12.1) runs 5 % and 9 % and the line without the lift"}

genset:
  n_node_temperatures: {value: 12, source: "Paper §3.5"}
  p_gen_step_w: {value: 1000.0, source: "docs/modelling.md §7: P_gen grid of the operating lines"}
  speed_step_rpm: {value: 10.0, source: "docs/modelling.md §7: engine speed grid searched along constant-power curves"}
  p_gen_min_w: {value: 0.0, source: "docs/modelling.md §7: engine on, generator unloaded (Eq. 18)"}
  poly_degree_fuel: {value: 3, source: "Paper §3.5"}
  poly_degree_exergy_destruction: {value: 3, source: "Paper §3.5"}
  poly_degree_heat_exergy: {value: 10, source: "Paper §3.5"}
  paper_rmse_pct_fuel: {value: 2.50, source: "Paper §3.5"}
  paper_rmse_pct_exergy_destruction: {value: 3.66, source: "Paper §3.5"}
  paper_rmse_pct_heat_exergy: {value: 2.43, source: "Paper §3.5"}
  positive_x_others: {value: allowed, source: "docs/modelling.md §11.4: engine points with X_others > 0 stay feasible, as the paper's Table 1 defines X_others by the balance; the engine calibration keeps X_others <= -0.145 kW everywhere (infeasible: the second-law filter)"}
