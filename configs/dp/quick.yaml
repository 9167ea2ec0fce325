# DP grid for quick solves (seconds on a laptop). Units in the key names.
# Bounds left out (null) are taken from the model: the SOC window of the battery,
# T0 to T_gen,max for the generator, the pack's power range for P_batt.
d_soc: 0.001          # 0.1 %
d_temp_c: 2.0
d_p_batt_w: 1000.0
soc_min: null
soc_max: null
temp_min_c: null
temp_max_c: null
p_batt_min_w: null
p_batt_max_w: null
