name: longhaul
description: >-
  FASTSim's long-haul drive cycle with road grade: about 23 h and 805 km of mostly highway driving, up to 121 km/h (beyond the M-ATV's 105 km/h top speed), grade within -2.3 % to +2.9 %.
provenance: >-
  fastsim/resources/cycles/longHaulDriveCycle.csv (gzip-compressed here) from the FASTSim 2.1.5 wheel on PyPI (NREL; Apache-2.0, notice in exms_gym/data/cycles/), fetched by scripts/fetch_standard_cycles.py; values unchanged.
data: cycles/longhaul.csv.gz
aux_power_kw: 0.0
