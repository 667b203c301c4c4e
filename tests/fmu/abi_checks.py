"""The FMU's C API under fmpy, as a host misuses it (tests/fmu.rs).

usage: abi_checks.py FMU

Two instances at once, fmi2Reset, bad inputs, unsupported calls and null
pointers: each must give the documented status and a logger message naming
the variable, never a crash. Prints "ok" at the end; any failed check
raises (exit code 1).
"""

import ctypes
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Error, fmi2OK, fmi2Warning

messages = []


def logger(component, instance_name, status, category, message):
    messages.append((status, message.decode()))


def make(md, unzipped, name):
    from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="itire", instanceName=name)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = defaultCallbacks.allocateMemory
    callbacks.freeMemory = defaultCallbacks.freeMemory
    # fmpy's C shim formats the variadic message before calling Python.
    addLoggerProxy(ctypes.byref(callbacks))
    fmu.instantiate(callbacks=callbacks)
    return fmu


def start(fmu):
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def raw_status(fmu, fn, *args):
    """Calls an fmi2 function of the library directly: fmpy raises on errors."""
    f = getattr(fmu.dll, fn)
    return f(fmu.component, *args)


def state(vx=22.0, fz=1200.0):
    return {"Fz": fz, "Fx": 50.0, "Fy": -300.0, "alpha": 0.01, "omega": vx / 0.245, "vx": vx}


def run(fmu, vr, steps, h=1e-3, t0=0.0):
    """Rolls all four wheels steadily; returns the outputs of L1 after the last step."""
    names = list(state())
    vrs = [vr[f"{w}.{n}"] for w in ["L1", "R1", "L2", "R2"] for n in names]
    for k in range(steps):
        fmu.setReal(vrs, [state()[n] for _ in range(4) for n in names])
        fmu.doStep(currentCommunicationPoint=t0 + k * h, communicationStepSize=h)
    outs = ["L1.est.t", "L1.est.Fz", "L1.est.Fy", "L1.feature.eps_x", "L1.now.Fz"]
    return fmu.getReal([vr[o] for o in outs]) + fmu.getInteger([vr["L1.estimates"], vr["L1.passages"]])


def expect_error(fmu, what, fn, *args, status=fmi2Error, naming=None):
    messages.clear()
    got = raw_status(fmu, fn, *args)
    assert got == status, f"{what}: status {got}, expected {status}"
    if naming is not None:
        assert any(naming in m for _, m in messages), f"{what}: no logger message naming {naming}: {messages}"


def main():
    fmu_path = sys.argv[1]
    md = read_model_description(fmu_path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(fmu_path)

    # Two instances at once give the same outputs as one alone.
    a = make(md, unzipped, "a")
    b = make(md, unzipped, "b")
    start(a)
    start(b)
    out_a = run(a, vr, 400)
    out_b = run(b, vr, 400)
    assert out_a == out_b, f"two instances differ: {out_a} vs {out_b}"
    assert out_a[-2] > 0, f"no estimate after 0.4 s of rolling: {out_a}"

    # fmi2Reset gives the run again, bit for bit.
    a.reset()
    start(a)
    assert run(a, vr, 400) == out_a, "fmi2Reset does not restart the instance"

    # A different seed is a different noise stream (the parameter is used).
    a.reset()
    a.setupExperiment(startTime=0.0)
    a.enterInitializationMode()
    a.setInteger([vr["seed"]], [7])
    a.exitInitializationMode()
    assert run(a, vr, 400) != out_a, "seed = 7 gave the outputs of seed = 1"

    # Bad inputs: fmi2Error (NaN, pressure), naming the variable; the car's states (Fz < 0, backwards
    # spin) are fmi2OK with a logger message naming the variable.
    c = ctypes.c_uint
    d = ctypes.c_double
    t_next = 0.4
    b.setReal([vr["R2.Fz"]], [float("nan")])
    expect_error(b, "NaN Fz", "fmi2DoStep", d(t_next), d(1e-3), 1, naming="R2.Fz")
    b.setReal([vr["R2.Fz"]], [-5.0])
    expect_error(b, "Fz < 0", "fmi2DoStep", d(t_next), d(1e-3), 1, status=fmi2OK, naming="R2.Fz")
    t_next += 1e-3
    b.setReal([vr["R2.Fz"], vr["L2.omega"]], [1000.0, -3.0])
    expect_error(b, "omega < 0", "fmi2DoStep", d(t_next), d(1e-3), 1, status=fmi2OK, naming="L2.omega")
    t_next += 1e-3
    b.setReal([vr["L2.omega"], vr["L1.pressure"]], [90.0, 0.0])
    expect_error(b, "pressure 0", "fmi2DoStep", d(t_next), d(1e-3), 1, naming="L1.pressure")
    b.setReal([vr["L1.pressure"]], [1.2e5])
    expect_error(b, "h = 0", "fmi2DoStep", d(t_next), d(0.0), 1, naming="communicationStepSize")
    expect_error(b, "h < 0", "fmi2DoStep", d(t_next), d(-1e-3), 1, naming="communicationStepSize")
    expect_error(b, "time jump", "fmi2DoStep", d(t_next + 1.0), d(1e-3), 1, naming="currentCommunicationPoint")
    # Off the 1 ms grid by more than its tolerance (1e-3 of a grid step): refused; within it: taken.
    expect_error(b, "off grid", "fmi2DoStep", d(t_next + 2e-4), d(1e-3), 1, naming="off the communication grid")
    expect_error(b, "step off grid", "fmi2DoStep", d(t_next), d(1.5e-3), 1, naming="multiple of the communication grid")
    assert raw_status(b, "fmi2DoStep", d(t_next), d(1e-3), 1) == fmi2OK, "good step after bad ones"
    last = b.getRealStatus(2)  # fmi2LastSuccessfulTime: the end of that step
    assert abs(last - (t_next + 1e-3)) < 1e-12, f"fmi2LastSuccessfulTime {last}, expected {t_next + 1e-3}"
    t_next += 1e-3
    assert raw_status(b, "fmi2DoStep", d(t_next + 3e-7), d(1e-3 - 2e-7), 1) == fmi2OK, "a point within the grid tolerance"

    # FMU states: a handle the instance did not hand out is refused; a null one is freed as a no-op.
    bogus = ctypes.c_void_p(0x1234)
    expect_error(b, "bogus state", "fmi2SetFMUstate", bogus, naming="not a state of this instance")
    size = ctypes.c_size_t()
    expect_error(b, "bogus state size", "fmi2SerializedFMUstateSize", bogus, ctypes.byref(size),
                 naming="not a state of this instance")
    null_state = ctypes.c_void_p()
    assert raw_status(b, "fmi2FreeFMUstate", ctypes.byref(null_state)) == fmi2OK, "freeing a null state"
    junk = (ctypes.c_char * 5)(*b"junk!")
    out_state = ctypes.c_void_p()
    expect_error(b, "junk bytes", "fmi2DeSerializeFMUstate", junk, ctypes.c_size_t(5), ctypes.byref(out_state),
                 naming="serialized state")

    # Unsupported calls and misuse: fmi2Error with a message.
    expect_error(b, "directional derivative", "fmi2GetDirectionalDerivative", None, ctypes.c_size_t(0), None,
                 ctypes.c_size_t(0), None, None, naming="not supported")
    buf = (ctypes.c_double * 1)()
    expect_error(b, "unknown vr", "fmi2GetReal", (c * 1)(99999), ctypes.c_size_t(1), buf, naming="99999")
    expect_error(b, "set output", "fmi2SetReal", (c * 1)(vr["L1.est.Fz"]), ctypes.c_size_t(1), buf, naming="L1.est.Fz")
    expect_error(b, "seed after init", "fmi2SetInteger", (c * 1)(vr["seed"]), ctypes.c_size_t(1),
                 (ctypes.c_int * 1)(3), naming="seed")
    # Null pointers.
    expect_error(b, "null vr", "fmi2GetReal", None, ctypes.c_size_t(1), buf, naming="null")
    expect_error(b, "null values", "fmi2GetReal", (c * 1)(vr["L1.Fz"]), ctypes.c_size_t(1), None, naming="null")
    assert b.dll.fmi2DoStep(None, d(0.0), d(1e-3), 1) == fmi2Error, "null component"

    # An unknown preset is refused before initialization ends.
    a.reset()
    a.setupExperiment(startTime=0.0)
    a.enterInitializationMode()
    vals = (ctypes.c_char_p * 1)(b"no-such-preset")
    expect_error(a, "unknown preset", "fmi2SetString", (c * 1)(vr["sensor_preset"]), ctypes.c_size_t(1), vals,
                 naming="no-such-preset")
    a.exitInitializationMode()

    for f in (a, b):
        f.terminate()
        f.freeInstance()
    print("ok")


if __name__ == "__main__":
    main()
