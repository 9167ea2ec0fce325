"""Regenerate the synthetic Munson missions shipped in ``exms_gym/data/missions/``.

The profiles are synthetic approximations of the Munson test course (the paper's
Fig. 13), not measured data; :mod:`exms_gym.missions.munson` documents how they are
built. The output depends only on the seed::

    python scripts/generate_munson.py            # default seed, the shipped files
    python scripts/generate_munson.py --seed 7 --out /tmp/munson
"""

from __future__ import annotations

import argparse
from pathlib import Path

from exms_gym.missions.cycles import write_cycle_csv
from exms_gym.missions.munson import DEFAULT_SEED, munson_profiles

DATA_DIR = Path(__file__).resolve().parents[1] / "exms_gym" / "data" / "missions"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="grade profile seed")
    parser.add_argument("--out", type=Path, default=DATA_DIR, help="output folder")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for stem, (speed, grade) in munson_profiles(seed=args.seed).items():
        path = args.out / f"{stem}.csv"
        write_cycle_csv(path, speed, grade)
        print(f"wrote {path} ({len(speed) - 1} s)")


if __name__ == "__main__":
    main()
