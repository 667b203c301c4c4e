"""Drive the itire FMU with fmpy from a run's timeseries.csv (tests/fmu.rs).

usage: drive.py FMU TIMESERIES_CSV OUT_CSV --step-ms N [--spin-angle-input] [--feed-mu]

A host loop as FMI 2.0 co-simulation prescribes: before fmi2DoStep(t, h)
the inputs are the tire state at t. The run's rows are the state at t = 0
and the states after each of its 1 ms steps (t = 1, 2, ... ms); the host
steps every N-th of them from t = 0.

Writes one row per new estimate of a wheel (its counter grew): the host time
the sensors reached, the wheel, the estimate's own instant and values, its
quality and fresh bits, and by how much the counter grew (more than 1: a
step released several estimates and only the newest is an output), and
its grip estimate (a column after fy) and validity (valid 0/1, slip region 0-3).
"""

import argparse
import csv
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

WHEELS = ["L1", "R1", "L2", "R2"]
# FMU input name -> timeseries.csv column (per wheel).
INPUTS = {
    "Fz": "fz",
    "Fx": "fx",
    "Fy": "fy",
    "alpha": "alpha",
    "kappa": "kappa",
    "gamma": "gamma",
    "omega": "omega",
    "vx": "vx",
    "pressure": "pressure",
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("fmu")
    ap.add_argument("timeseries")
    ap.add_argument("out")
    ap.add_argument("--step-ms", type=int, required=True)
    ap.add_argument("--spin-angle-input", action="store_true")
    ap.add_argument("--feed-mu", action="store_true")
    a = ap.parse_args()

    inputs = dict(INPUTS)
    if a.spin_angle_input:
        inputs["spin_angle"] = "spin_angle"
    if a.feed_mu:
        inputs["mu_x"] = "mu_x"
        inputs["mu_y"] = "mu_y"

    md = read_model_description(a.fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with open(a.timeseries, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        col = {name: i for i, name in enumerate(header)}
        cols = [col[f"{w}_{c}"] for w in WHEELS for c in inputs.values()]
        rows = [(float(r[col["t"]]), [float(r[i]) for i in cols]) for r in reader]
    in_vrs = [vr[f"{w}.{name}"] for w in WHEELS for name in inputs]
    count_vrs = [vr[f"{w}.estimates"] for w in WHEELS]
    est_names = ["est.t", "est.alpha", "est.Fz", "est.Fx", "est.Fy", "est.grip"]
    int_names = ["est.quality", "est.fresh", "est.valid", "est.region"]

    unzipped = extract(a.fmu)
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="drive",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    if a.spin_angle_input:
        fmu.setBoolean([vr["spin_angle_input"]], [True])
    fmu.exitInitializationMode()

    h = a.step_ms * 1e-3
    # Host points: every N-th row from the first, the state at t = 0.
    points = rows[:: a.step_ms]
    counts = [0] * 4
    out = []
    for t, values in points:
        fmu.setReal(in_vrs, values)
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        new = fmu.getInteger(count_vrs)
        for k, w in enumerate(WHEELS):
            if new[k] != counts[k]:
                est = fmu.getReal([vr[f"{w}.{n}"] for n in est_names])
                q, fresh, valid, region = fmu.getInteger([vr[f"{w}.{n}"] for n in int_names])
                out.append(
                    [repr(t), w] + [repr(x) for x in est] + [q, fresh, new[k] - counts[k], valid, region]
                )
                counts[k] = new[k]
    fmu.terminate()
    fmu.freeInstance()

    with open(a.out, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(
            ["host_t", "wheel", "t", "alpha", "fz", "fx", "fy", "grip", "quality", "fresh", "released", "valid", "region"]
        )
        wr.writerows(out)
    print(f"{len(points)} steps, {len(out)} estimates", file=sys.stderr)


if __name__ == "__main__":
    main()
