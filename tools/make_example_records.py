"""Write three synthetic lab records (CSV, deg/h) for the README's worked calibration example.

    python tools/make_example_records.py OUTDIR
gives warmup_20C.csv, warmup_22C.csv (calibration) and warmup_25C.csv (a later run that leaves
the calibrated range), 10 Hz gyro with the 1 Hz temperature held, navigation-grade FOG.
"""

import sys
from pathlib import Path

from insthermal.records import ThermalRecord, write_record_csv
from sim.lab import synthetic_record


def main(outdir):
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    for amb, seed in ((20, 1), (22, 2), (25, 3)):
        r = synthetic_record("warmup", float(amb), 7200.0, 10.0, grade="navigation", seed=seed).record
        write_record_csv(out / f"warmup_{amb}C.csv", ThermalRecord(r.t_s, r.temp_c, r.gyro, gyro_unit="deg/h"))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "example-records")
