"""dp_benchmark: Dynamic Programming over (SOC, T_gen) with control P_batt (paper §3)."""
