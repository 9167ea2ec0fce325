# DP grid for the reference every online policy's gap is measured against
# (`exms evaluate`'s default): between the quick and the paper grid (§3.3: 0.01 %, 1 C,
# 100 W), chosen by measurement so that its SOC-corrected totals stay close to the paper
# grid's on each objective's own metric at a fraction of its cost. The battery-power step
# sets the error. The step was chosen under an earlier engine model (the Seiliger trace,
# now profile m_atv-seiliger), on munson-slope for heat exergy, then the hardest pair: the
# error against the paper grid was 0.056 % at dSOC 0.025 % and 250 W (0.054 % at dSOC
# 0.02 %), 0.041 % at 0.025 % and 200 W, 0.035 % at 0.05 % and 150 W (35 s), 0.019 % at
# 0.05 % and 100 W (55 s; 0.010 % at 0.025 % and 100 W, 66 s). Under the current model
# the largest error at this grid is 0.0085 %, fuel on munson-slope. Its measured error
# against the paper grid, per mission and objective, is stored in
# agents/data/reference_error.json (`exms dp convergence --publish`).
# Bounds left out (null) are taken from the model: the SOC window of the battery,
# T0 to T_gen,max for the generator, the pack's power range for P_batt.
d_soc: 0.0005         # 0.05 %
d_temp_c: 1.0
d_p_batt_w: 150.0
soc_min: null
soc_max: null
temp_min_c: null
temp_max_c: null
p_batt_min_w: null
p_batt_max_w: null
