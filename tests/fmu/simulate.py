"""fmpy's one-liner host: simulate_fmu with a run's timeseries.csv as its input signal (tests/fmu).

usage: simulate.py FMU TIMESERIES_CSV OUT_CSV

fmpy.simulate_fmu at a 1 ms step (output_interval = step_size = 1e-3) from 0
to the run's last instant; the input is the run's tire state per wheel, with
the CSV's own times. fmpy writes its time as start + n * 1e-3 and its steps
as differences of those. Writes the estimates as drive.py does (one row per
new estimate of a wheel), from the recorded outputs.
"""

import csv
import sys

import numpy as np
from fmpy import read_model_description, simulate_fmu

WHEELS = ["L1", "R1", "L2", "R2"]
INPUTS = {"Fz": "fz", "Fx": "fx", "Fy": "fy", "alpha": "alpha", "kappa": "kappa", "gamma": "gamma",
          "omega": "omega", "vx": "vx", "pressure": "pressure"}
EST = ["est.t", "est.alpha", "est.Fz", "est.Fx", "est.Fy", "est.grip"]
INT = ["est.quality", "est.fresh", "estimates", "est.valid", "est.region"]


def main():
    fmu_path, ts_path, out_path = sys.argv[1:4]
    with open(ts_path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        col = {n: i for i, n in enumerate(header)}
        rows = [r for r in reader]
    names = [f"{w}.{n}" for w in WHEELS for n in INPUTS]
    dtype = [("time", np.float64)] + [(n, np.float64) for n in names]
    signal = np.array(
        [tuple([float(r[col["t"]])] + [float(r[col[f"{w}_{c}"]]) for w in WHEELS for c in INPUTS.values()])
         for r in rows],
        dtype=dtype,
    )
    outputs = [f"{w}.{n}" for w in WHEELS for n in EST + INT]
    md = read_model_description(fmu_path)
    result = simulate_fmu(
        fmu_path,
        start_time=0.0,
        stop_time=float(rows[-1][col["t"]]),
        step_size=1e-3,
        output_interval=1e-3,
        input=signal,
        output=outputs,
    )
    out = []
    counts = [0] * 4
    for rec in result:
        for k, w in enumerate(WHEELS):
            n = int(rec[f"{w}.estimates"])
            if n != counts[k]:
                est = [float(rec[f"{w}.{e}"]) for e in EST]
                q, fresh, valid, region = (int(rec[f"{w}.{e}"]) for e in ["est.quality", "est.fresh", "est.valid", "est.region"])
                out.append([repr(float(rec["time"])), w] + [repr(x) for x in est] + [q, fresh, n - counts[k], valid, region])
                counts[k] = n
    with open(out_path, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["host_t", "wheel", "t", "alpha", "fz", "fx", "fy", "grip", "quality", "fresh", "released", "valid", "region"])
        wr.writerows(out)
    print(f"FMI {md.fmiVersion}: {len(result)} samples, {len(out)} estimates", file=sys.stderr)


if __name__ == "__main__":
    main()
