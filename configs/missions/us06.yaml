name: us06
description: >-
  EPA US06 Supplemental FTP: aggressive driving with hard accelerations, 600 s, 12.9 km, up to 129 km/h (beyond the M-ATV's 105 km/h top speed), flat.
provenance: >-
  fastsim/resources/cycles/us06.csv from the FASTSim 2.1.5 wheel on PyPI (NREL; Apache-2.0, notice in exms_gym/data/cycles/), fetched by scripts/fetch_standard_cycles.py; values unchanged.
data: cycles/us06.csv
aux_power_kw: 0.0
