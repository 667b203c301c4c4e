"""Random call orders into the FMU's C API under fmpy (tests/fmu).

usage: call_orders.py FMU [SEQUENCES]

Each sequence instantiates an instance (every other one also initializes it) and makes 40 calls drawn at random
(seeded, so a failure repeats): setup, initialization in and out of order,
doStep with h <= 0, NaN and huge steps, setReal of inputs, outputs and unknown
references with NaN, infinite, negative and huge values, getReal, reset and
terminate in any state, FMU states got, set, freed, serialized and
deserialized (also from truncated and corrupted bytes, and freed twice), then
frees the instance (and the states it still holds). Works on the FMI 2.0
and the FMI 3.0 FMU. Every call must return a status (fmpy raises
FMICallException on an error, which is fine); the host process must never
crash or abort. Prints "ok N calls" at the end.
"""

import math
import random
import sys

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

fmu_path = sys.argv[1]
sequences = int(sys.argv[2]) if len(sys.argv) > 2 else 300
md = read_model_description(fmu_path)
unzipped = extract(fmu_path)
fmi3 = md.fmiVersion.startswith("3")
real_type = "Float64" if fmi3 else "Real"
reals = [v.valueReference for v in md.modelVariables if v.type == real_type]
inputs = [v.valueReference for v in md.modelVariables if v.type == real_type and v.causality == "input"]
values = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e308, -1e308, 1e-300, 1200.0, 22.0, 0.01]
steps = [1e-3, 5e-4, 2e-3, 0.0, -1e-3, math.nan, math.inf, 1e9, 1e-12]

rng = random.Random(20261223)
calls = 0
steps_taken = 0
for s in range(sequences):
    cls = FMU3Slave if fmi3 else FMU2Slave
    fmu = cls(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="itire", instanceName=f"seq{s}")
    set_real = fmu.setFloat64 if fmi3 else fmu.setReal
    get_real = fmu.getFloat64 if fmi3 else fmu.getReal
    get_state = fmu.getFMUState if fmi3 else fmu.getFMUstate
    set_state = fmu.setFMUState if fmi3 else fmu.setFMUstate
    free_state = fmu.freeFMUState if fmi3 else fmu.freeFMUstate
    serialize = fmu.serializeFMUState if fmi3 else fmu.serializeFMUstate
    deserialize = fmu.deserializeFMUState if fmi3 else fmu.deSerializeFMUstate
    fmu.instantiate()
    t = 0.0
    states = []
    blobs = []
    # Half the sequences start from a running instance, so that the calls
    # also meet an instance mid-simulation, not only refusals before it.
    if s % 2 == 0:
        if fmi3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    for _ in range(40):
        op = rng.choice(["setup", "enter", "exit", "step", "step", "step", "set", "set", "get", "reset", "terminate",
                         "getstate", "setstate", "freestate", "serialize", "deserialize"])
        try:
            if op == "setup":
                if fmi3:
                    fmu.enterInitializationMode(startTime=rng.choice([0.0, 1.0, -1.0, math.nan]))
                else:
                    fmu.setupExperiment(startTime=rng.choice([0.0, 1.0, -1.0, math.nan]))
            elif op == "enter":
                if fmi3:
                    fmu.enterStepMode()
                else:
                    fmu.enterInitializationMode()
            elif op == "getstate":
                states.append(get_state())
            elif op == "setstate" and states:
                set_state(rng.choice(states))
            elif op == "freestate" and states:
                # Freed states stay in the list: setting or freeing them again must be refused, not crash.
                st = rng.choice(states)
                free_state(st)
            elif op == "serialize" and states:
                blobs.append(serialize(rng.choice(states)))
            elif op == "deserialize":
                blob = rng.choice(blobs) if blobs else b""
                cut = rng.choice(["whole", "truncated", "corrupt"])
                if cut == "truncated":
                    blob = blob[: rng.randint(0, max(0, len(blob) - 1))]
                elif cut == "corrupt" and blob:
                    i = rng.randrange(len(blob))
                    blob = blob[:i] + bytes([blob[i] ^ 0xFF]) + blob[i + 1 :]
                states.append(deserialize(blob))
            elif op == "exit":
                fmu.exitInitializationMode()
            elif op == "step":
                h = rng.choice(steps)
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                steps_taken += 1
                if math.isfinite(h) and 0 < h < 1:
                    t += h
            elif op == "set":
                pool = inputs if rng.random() < 0.7 else reals + [999999]
                vrs = rng.sample(pool, k=min(len(pool), rng.randint(1, 8)))
                set_real(vrs, [rng.choice(values) for _ in vrs])
            elif op == "get":
                vrs = rng.sample(reals, k=min(len(reals), rng.randint(1, 8))) + rng.choice([[], [999999]])
                get_real(vrs)
            elif op == "reset":
                fmu.reset()
                t = 0.0
            elif op == "terminate":
                fmu.terminate()
        except FMICallException:
            pass
        calls += 1
    fmu.freeInstance()

# The sequences must reach the running state, not only be refused early.
assert steps_taken > 0, f"no step was taken in {sequences} sequences"
print(f"ok {calls} calls, {steps_taken} steps taken")
