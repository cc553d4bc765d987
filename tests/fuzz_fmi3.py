#!/usr/bin/env python3
"""Call-sequence fuzzer for the project's FMI 3.0 FMUs (target/fmu3, target/test-fmu3): the
FMI 2.0 fuzzer's sequences (fuzz_fmi.py: NULL pointers with non-zero lengths, unknown value
references, the wrong types, NaN and infinite values, booleans other than 0 and 1, bad steps,
corrupted serialized states, another instance's pointer as a state) through the fmi3*
functions, with FMI 3.0's own hostile arguments on top (an `nValues` that is not what the
variables hold, an array element's own value reference, eventModeUsed), every status checked
against the FMI 3.0 Co-Simulation state table (without event mode): a call the table forbids
in every state the instance can be in must not return fmi3OK or fmi3Warning.

Run by tests/test_fuzz.py in child processes. Standalone:

    .venv/bin/python tests/fuzz_fmi3.py FMU [--seconds S] [--seed N] [--progress FILE]
"""
import ctypes
import math
import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from ctypes import CFUNCTYPE, c_bool, c_char_p, c_double, c_int, c_int32, c_int64, c_size_t
from ctypes import c_uint, c_uint8, c_void_p

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fuzz_fmi as f2  # noqa: E402
from fuzz_fmi import OK, WARNING, ERROR_STATE, FAILED, INSTANTIATED, INIT, TERMINATED  # noqa: E402

STEP = f2.COMPLETE  # FMI 3.0's Step Mode is FMI 2.0's stepComplete
ALIVE = f2.ALIVE
GETTABLE = {INIT, STEP, FAILED, TERMINATED, ERROR_STATE}
SETTABLE = {INSTANTIATED, INIT, STEP}
ALLOWED = {
    "fmi3SetDebugLogging": ALIVE,
    "fmi3EnterInitializationMode": {INSTANTIATED},
    "fmi3ExitInitializationMode": {INIT},
    "fmi3Terminate": {STEP, FAILED},
    "fmi3Reset": ALIVE,
    "fmi3EnterEventMode": set(),  # no event mode
    "fmi3EnterStepMode": set(),
    "fmi3GetFloat64": GETTABLE, "fmi3GetInt32": GETTABLE, "fmi3GetInt64": GETTABLE,
    "fmi3GetBoolean": GETTABLE, "fmi3GetString": GETTABLE,
    "fmi3SetFloat64": SETTABLE, "fmi3SetInt32": SETTABLE, "fmi3SetInt64": SETTABLE,
    "fmi3SetBoolean": SETTABLE, "fmi3SetString": SETTABLE,
    # types with no variables: OK only for no value references, where a get or set may be
    "fmi3GetFloat32": GETTABLE, "fmi3SetFloat32": SETTABLE, "fmi3GetUInt8": GETTABLE,
    "fmi3GetFMUState": ALIVE, "fmi3SetFMUState": ALIVE, "fmi3FreeFMUState": ALIVE,
    "fmi3SerializedFMUStateSize": ALIVE, "fmi3SerializeFMUState": ALIVE,
    "fmi3DeserializeFMUState": ALIVE,
    "fmi3DoStep": {STEP},
    "fmi3GetDirectionalDerivative": set(), "fmi3GetClock": set(), "fmi3UpdateDiscreteStates": set(),
}
AFTER = {
    "fmi3EnterInitializationMode": INIT,
    "fmi3ExitInitializationMode": STEP,
    "fmi3Terminate": TERMINATED,
    "fmi3Reset": INSTANTIATED,
    "fmi3DoStep": STEP,
}

LOG = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)


class Fmu3:
    def __init__(self, path):
        self.dir = tempfile.mkdtemp(prefix="fuzz-fmu3-")
        with zipfile.ZipFile(path) as z:
            z.extractall(self.dir)
        md = ET.parse(os.path.join(self.dir, "modelDescription.xml")).getroot()
        assert md.get("fmiVersion") == "3.0", path
        self.token = md.get("instantiationToken").encode()
        ident = md.find("CoSimulation").get("modelIdentifier")
        self.lib = ctypes.CDLL(os.path.join(self.dir, "binaries", "x86_64-linux", ident + ".so"))
        self.resources = (os.path.join(self.dir, "resources") + "/").encode()
        # value reference -> number of values, by FMI 3.0 type (Enumerations are Int64)
        self.vars = {"Float64": {}, "Int32": {}, "Int64": {}, "Boolean": {}, "String": {}}
        self.elements = []  # array elements' own value references (not FMI 3.0 variables)
        for v in md.find("ModelVariables"):
            if v.get("name") in f2.FUZZ_SKIP or v.get("causality") == "independent":
                continue
            kind = "Int64" if v.tag == "Enumeration" else v.tag
            dims = v.findall("Dimension")
            n = int(dims[0].get("start")) if dims else 1
            vr = int(v.get("valueReference"))
            self.vars[kind][vr] = n
            self.elements.extend(range(vr + 1, vr + n))
        self.messages = 0

        def log(env, status, category, message):
            self.messages += 1

        self.log = LOG(log)
        lib = self.lib
        lib.fmi3InstantiateCoSimulation.restype = c_void_p
        lib.fmi3InstantiateCoSimulation.argtypes = [
            c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_bool, c_bool, c_void_p, c_size_t,
            c_void_p, LOG, c_void_p]
        lib.fmi3FreeInstance.restype = None
        lib.fmi3FreeInstance.argtypes = [c_void_p]
        for name in ALLOWED:
            getattr(lib, name).restype = c_int
        lib.fmi3EnterInitializationMode.argtypes = [c_void_p, c_uint8, c_double, c_double,
                                                    c_uint8, c_double]
        lib.fmi3DoStep.argtypes = [c_void_p, c_double, c_double, c_uint8] + [c_void_p] * 4

    def close(self):
        shutil.rmtree(self.dir, ignore_errors=True)


CTYPE = {"Float64": c_double, "Int32": c_int32, "Int64": c_int64, "Boolean": c_uint8,
         "String": c_char_p}


class Sequence3(f2.Sequence):
    ALLOWED = ALLOWED
    AFTER = AFTER
    N = {"get": "fmi3GetFMUState", "set": "fmi3SetFMUState", "free": "fmi3FreeFMUState",
         "size": "fmi3SerializedFMUStateSize", "serialize": "fmi3SerializeFMUState",
         "deserialize": "fmi3DeserializeFMUState", "reset": "fmi3Reset",
         "terminate": "fmi3Terminate", "free_instance": "fmi3FreeInstance"}

    def instantiate(self):
        r = self.rng
        name = r.choice([b"fuzz", b"fuzz", b"", b"  ", None])
        token = self.f.token if r.random() < 0.9 else r.choice([b"{wrong}", None])
        res = self.f.resources if r.random() < 0.9 else r.choice([None, b"/nowhere/"])
        event_mode = r.random() < 0.03
        self.stats["calls"] += 1
        c = self.f.lib.fmi3InstantiateCoSimulation(name, token, res, False, r.random() < 0.5,
                                                    event_mode, False, None, 0, None,
                                                    self.f.log, None)
        if c:
            self.c = c
            self.possible = {INSTANTIATED}
        return c

    def values(self, kind):
        """Value references of `kind` (with their values' count), sometimes hostile."""
        r = self.rng
        pool = list(self.f.vars[kind].items()) or [(0, 1)]
        chosen = [r.choice(pool) for _ in range(r.choice([0, 1, 1, 2, 3]))]
        vrs = [vr for vr, _ in chosen]
        n = sum(k for _, k in chosen)
        x = r.random()
        if x < 0.08:
            vrs.append(r.choice([9999, 2**32 - 1]))  # unknown
        elif x < 0.14 and self.f.elements:
            vrs.append(r.choice(self.f.elements))  # an element's own value reference
            n += 1
        elif x < 0.2 and self.f.vars["Float64"] and kind != "Float64":
            vrs.append(r.choice(list(self.f.vars["Float64"])))  # the wrong type
            n += 1
        if r.random() < 0.1:
            n = max(0, n + r.choice([-1, 1, 5]))  # nValues not what they hold
        return vrs, n

    def value(self, kind):
        r = self.rng
        if kind == "Float64":
            return self.real()
        if kind in ("Int32", "Int64"):
            return r.choice([0, 1, 2, -1, 7, 2**31 - 1])
        if kind == "Boolean":
            return r.choice([0, 1, 1, 2, 255])
        return r.choice([b"x", b"", None, "\u00e9".encode()])

    def random_call(self, x):
        r, f, c = self.rng, self.f, c_void_p(self.c)
        if x < 0.14:
            self.call("fmi3EnterInitializationMode", c, r.choice([0, 1, 2]), 1e-6,
                      r.choice([0.0, 0.0, 1.0, math.nan, 1e15]), r.choice([0, 1, 1, 3]),
                      r.choice([10.0, 1e-3, math.nan, -1.0]))
        elif x < 0.20:
            self.call("fmi3ExitInitializationMode", c)
        elif x < 0.40:
            t, h = self.step()
            flags = [c_uint8() for _ in range(3)]
            last = c_double()
            outs = [ctypes.byref(b) for b in flags] + [ctypes.byref(last)]
            if r.random() < 0.03:
                outs[r.randrange(4)] = None
            if self.call("fmi3DoStep", c, t, h, r.choice([0, 1, 2]), *outs) in (OK, WARNING):
                self.t = t + h
        elif x < 0.48:
            kind = r.choice(list(CTYPE))
            vrs, n = self.values(kind)
            vr = self.array(c_uint, vrs)
            out = (CTYPE[kind] * max(1, n))() if r.random() > 0.05 or not n else None
            self.call(f"fmi3Get{kind}", c, vr, c_size_t(len(vrs)), out, c_size_t(n))
        elif x < 0.60:
            kind = r.choice(list(CTYPE))
            vrs, n = self.values(kind)
            vr = self.array(c_uint, vrs)
            vals = self.array(CTYPE[kind], [self.value(kind) for _ in range(n)])
            self.call(f"fmi3Set{kind}", c, vr, c_size_t(len(vrs)), vals, c_size_t(n))
        elif x < 0.85 and self.state_call(x):
            pass
        elif x < 0.88:
            self.call("fmi3Terminate", c)
        elif x < 0.91:
            if self.call("fmi3Reset", c) in (OK, WARNING):
                self.t = 0.0
        elif x < 0.94:
            cats = (c_char_p * 2)(r.choice([b"logAll", b"logEvents", b"nonsense", None]),
                                  b"logStatusError")
            self.call("fmi3SetDebugLogging", c, r.choice([0, 1, 2]), c_size_t(r.choice([0, 1, 2])),
                      cats if r.random() < 0.9 else None)
        elif x < 0.97:
            name = r.choice(["fmi3GetFloat32", "fmi3SetFloat32", "fmi3GetUInt8"])
            vrs = [r.choice([0, 1, 9999])] if r.random() < 0.7 else []
            buf = (ctypes.c_double * 2)()
            self.call(name, c, self.array(c_uint, vrs), c_size_t(len(vrs)), buf, c_size_t(len(vrs)))
        elif x < 0.99:
            name = r.choice(["fmi3EnterEventMode", "fmi3EnterStepMode"])
            self.call(name, c)
        else:
            self.free()


def main():
    return f2.main(fmu_class=Fmu3, sequence_class=Sequence3)


if __name__ == "__main__":
    sys.exit(main())
