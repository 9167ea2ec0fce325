# The paper's DP grid (§3.3): dSOC = 0.01 %, dT_gen = 1 C, dP_batt = 100 W.
# Bounds left out (null) are taken from the model: the SOC window of the battery,
# T0 to T_gen,max for the generator, the pack's power range for P_batt.
d_soc: 0.0001         # 0.01 %
d_temp_c: 1.0
d_p_batt_w: 100.0
soc_min: null
soc_max: null
temp_min_c: null
temp_max_c: null
p_batt_min_w: null
p_batt_max_w: null
