name: wltc3
description: >-
  WLTC class 3b (UN GTR No. 15, worldwide harmonized light vehicles test cycle): low, medium, high and extra-high phases, 1,800 s, 23.3 km, up to 131 km/h (beyond the M-ATV's 105 km/h top speed), flat.
provenance: >-
  fastsim/resources/cycles/wltc_3b.csv from the FASTSim 2.1.5 wheel on PyPI (NREL; Apache-2.0, notice in exms_gym/data/cycles/), fetched by scripts/fetch_standard_cycles.py; values unchanged.
data: cycles/wltc3.csv
aux_power_kw: 0.0
