"""Drive the itire FMU with fmpy from a run's timeseries.csv (tests/fmu.rs).

usage: drive.py FMU TIMESERIES_CSV OUT_CSV --step-ms N [--spin-angle-input] [--feed-mu]
                [--time csv|kh|sum|round9] [--rollback N [--serialize]] [--strict]
                [--airborne STEP] [--faults RATE]

A host loop as FMI 2.0 or 3.0 co-simulation prescribes (the FMU's
modelDescription says which): before DoStep(t, h) the inputs are the tire
state at t. The run's rows are the state at t = 0 and the states after each
of its 1 ms steps (t = 1, 2, ... ms); the host steps every N-th of them from
t = 0. How the host writes its time: the CSV's own t (csv), k*h (kh), a
running sum t += h (sum), or k*h rounded to 1e-9 s (round9).

--rollback N: every N-th step is taken, rolled back to the state saved before
it (GetFMUstate/SetFMUstate; with --serialize through Serialize/DeSerialize)
and taken again. --strict: any status other than OK raises (a host that stops
on warnings). --airborne STEP: that step's L1.Fz is -50 N (one airborne step).
--faults RATE: every [sensor.faults] rate parameter set to RATE per second.

Writes one row per new estimate of a wheel (its counter grew): the host time
the sensors reached, the wheel, the estimate's own instant and values, its
quality and fresh bits, and by how much the counter grew (more than 1: a
step released several estimates and only the newest is an output), and
its grip estimate (a column after fy) and validity (valid 0/1, slip region 0-3).
"""

import argparse
import csv
import sys

from ctypes import c_int

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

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
    ap.add_argument("--time", choices=["csv", "kh", "sum", "round9"], default="csv")
    ap.add_argument("--rollback", type=int, default=0)
    ap.add_argument("--serialize", action="store_true")
    ap.add_argument("--strict", action="store_true")
    ap.add_argument("--airborne", type=int, default=-1)
    ap.add_argument("--faults", type=float, default=0.0)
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

    fmi3 = md.fmiVersion.startswith("3")
    unzipped = extract(a.fmu)
    cls = FMU3Slave if fmi3 else FMU2Slave
    fmu = cls(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="drive",
    )
    if a.strict:
        # A host that treats every status other than OK as an error.
        call = fmu._call

        def strict(fname, *args):
            res = call(fname, *args)
            if fmu._functions[fname].restype == c_int and res != 0:
                raise FMICallException(function=fname, status=res)
            return res

        fmu._call = strict
    set_real = fmu.setFloat64 if fmi3 else fmu.setReal
    get_real = fmu.getFloat64 if fmi3 else fmu.getReal
    get_int = fmu.getInt32 if fmi3 else fmu.getInteger
    set_int = fmu.setInt32 if fmi3 else fmu.setInteger
    fmu.instantiate()
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    if a.spin_angle_input:
        fmu.setBoolean([vr["spin_angle_input"]], [True])
    if a.faults > 0:
        rates = [v for v in md.modelVariables if v.name.startswith("faults.") and v.name.endswith("_rate")]
        assert len(rates) == 4, [v.name for v in rates]
        set_real([v.valueReference for v in rates], [a.faults] * len(rates))
        set_int([vr["faults.seed"]], [7])
    fmu.exitInitializationMode()

    h = a.step_ms * 1e-3
    # Host points: every N-th row from the first, the state at t = 0.
    points = rows[:: a.step_ms]
    counts = [0] * 4
    out = []
    rollbacks = 0
    t_sum = 0.0
    fz_l1 = in_vrs.index(vr["L1.Fz"])
    for k_step, (t_csv, values) in enumerate(points):
        t = {"csv": t_csv, "kh": k_step * h, "sum": t_sum, "round9": round(k_step * h, 9)}[a.time]
        t_sum += h
        if k_step == a.airborne:
            values = list(values)
            values[fz_l1] = -50.0
        repeat = a.rollback > 0 and k_step % a.rollback == a.rollback - 1
        if repeat:
            state = fmu.getFMUState() if fmi3 else fmu.getFMUstate()
            set_real(in_vrs, values)
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            # Roll back (through bytes with --serialize) and take the step again.
            if a.serialize:
                data = fmu.serializeFMUState(state)
                (fmu.freeFMUState if fmi3 else fmu.freeFMUstate)(state)
                state = fmu.deserializeFMUState(data) if fmi3 else fmu.deSerializeFMUstate(data)
            fmu.setFMUState(state) if fmi3 else fmu.setFMUstate(state)
            (fmu.freeFMUState if fmi3 else fmu.freeFMUstate)(state)
            rollbacks += 1
        set_real(in_vrs, values)
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        new = get_int(count_vrs)
        for k, w in enumerate(WHEELS):
            if new[k] != counts[k]:
                est = get_real([vr[f"{w}.{n}"] for n in est_names])
                q, fresh, valid, region = get_int([vr[f"{w}.{n}"] for n in int_names])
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
    quality = sum(1 for r in out if r[8] & 1)
    print(
        f"{len(points)} steps, {len(out)} estimates, {rollbacks} roll-backs, {quality} estimates with a fault seen",
        file=sys.stderr,
    )


if __name__ == "__main__":
    main()
