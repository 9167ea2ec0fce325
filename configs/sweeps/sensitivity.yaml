# One-at-a-time sensitivity of the paper's findings: `exms sensitivity --out DIR`
# (agents/sensitivity.py; docs/modelling.md §12). Each parameter moves alone from the base
# profile to each of its values; every variant solves every mission for every objective
# by DP. A parameter sets one key path of the vehicle configuration (`set`, the values are
# the key's values) or scales several together (`scale`, the values are factors on the
# base profile's values); `with` sets other keys alongside every value. A value the base
# already has is no variant, so the same study runs around m_atv and m_atv-paper
# (`--vehicle`). Every range names its source.
missions: [munson, munson-slope, munson-slope-aux40]
objectives: [fuel, exergy_destruction, heat_exergy]
grid: quick
costs: poly

parameters:
  friction_law:
    label: generator friction law
    set: generator.friction_law
    values: [viscous, text]
    source: "Paper Table 2 gives c_fric in N m s (viscous, P = c*omega^2), App. A writes P_fric = c_fric*omega; docs/modelling.md §11.1, §12.1"
  reactances:
    label: generator reactances
    set: generator.reactances
    values: [scaled, constant]
    source: "Paper Table 2 gives X1, X2, X_M at 60 Hz only, Eq. A3 scales the voltage alone; docs/modelling.md §11.2, §12.1"
  destruction_terms:
    label: iron loss in the generator's destruction
    set: generator.destruction_terms
    values: [with_iron, eq11]
    source: "Paper Eq. 11 leaves P_iron out of X_dest,IM, Eq. 10 heats the machine with it; docs/modelling.md §11.3, §12.1"
  x_others_filter:
    label: engine points with X_others > 0
    set: genset.positive_x_others
    values: [allowed, infeasible]
    source: "Paper Table 1 defines X_others by the balance, the second law wants it <= 0; docs/modelling.md §11.4, §12.1"
  wall_temp:
    label: engine wall temperature
    unit: K
    set: engine.wall_temp_k
    values: [430.0, 650.0]
    source: "Heywood, Internal Combustion Engine Fundamentals (1988), ch. 12: the liner's gas side held below about 450 K for its oil film, piston crowns and fire decks of heavy-duty diesels up to about 650 K; docs/modelling.md §6.8, §11.5, §12.1"
  cool_wall_filtered:
    label: engine wall temperature, points with X_others > 0 infeasible
    unit: K
    set: engine.wall_temp_k
    with: {genset.positive_x_others: infeasible}
    values: [430.0]
    source: "Heywood, Internal Combustion Engine Fundamentals (1988), ch. 12 (the cool end of the wall range), with the second-law filter of docs/modelling.md §11.4, which a cool wall makes bind; docs/modelling.md §12.1"
  c_gen:
    label: generator thermal capacity
    unit: J/K
    set: generator.thermal_capacity_j_per_k
    values: [29126.0, 150000.0, 759900.0]
    source: "Paper Table 2 prints 29.126 J/K, 29,126 J/K being the motor's (Paper Table 2, ref. [22]); 759,900 J/K is m c_p of a 1.7 t 268 kW machine of iron (docs/modelling.md §5.5); 150 kJ/K a winding-and-core node of a fifth of that; docs/modelling.md §11.6, §12.1"
  motor_losses:
    label: traction-motor losses (k_cu, k_fe, k_fr together)
    unit: ×
    scale: [motor.copper_loss_w_per_nm2, motor.iron_loss_w_per_rad_s_1p5, motor.friction_loss_w_per_rad2_s2]
    values: [0.5, 1.5]
    source: "docs/modelling.md §3.2, §12.1: the three coefficients are fitted to one efficiency curve; half or one and a half times every loss spans the peak efficiencies of traction IPMSMs"
  r_c:
    label: generator iron-loss resistance R_C
    unit: Ω
    set: generator.rc_ohm
    values: [50.0, 400.0]
    source: "Paper App. A assumes R_C = 100 Ohm; 50-400 Ohm puts the iron loss at 460 V between 4.2 and 0.5 kW, 1.6-0.2 % of the 268 kW rating; docs/modelling.md §12.1"
  p_gen_min:
    label: least generator power P_gen,min (the engine never stops)
    unit: W
    set: genset.p_gen_min_w
    values: [8000.0]
    source: "Paper Eq. 18 bounds P_gen below without a value and has no engine-off state (docs/modelling.md §7.2); 8 kW is the power below which the paper's ExMS 2 never runs (Paper §4, Fig. 18); docs/modelling.md §12.1"
  light_load_fuel:
    label: light-load fuel lifted to a published no-load fuel, fading by this share of full load
    unit: "τ/τ_fl"
    set: engine.light_load_fade
    with: {engine.light_load_fuel: vecto_6_9l}
    values: [0.05, 0.07, 0.09]
    source: "VECTO's generic 175kW 6.8l engine (European Commission, TU Graz; EUPL 1.2): its no-load fuel, scaled to 10 L at equal MEP, lies 10-22 % above the model's at every speed (12-54 % above its Willans line's), its rows at 0 and 96 N m set the lift's fade at 3-9 % of full-load torque, of which the quadratic fade admits 4.65 % and more (below, the fuel would fall with torque at 800 rpm); docs/modelling.md §6.11, §6.12, §12.1"
  willans_light_load:
    label: light-load fuel on the straight Willans line, without the published lift
    set: engine.light_load_fuel
    with: {engine.light_load_fade: null}
    values: [null]
    source: "The Willans line fitted where the map is straight (docs/modelling.md §6.5), as every profile took it before the lift of §6.12; it lies below both published no-load fuels at every speed (§6.11), so it bounds the light-load fuel from below; docs/modelling.md §12.1"
