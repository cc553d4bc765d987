#!/usr/bin/env python3
"""Call-sequence fuzzer for the project's FMUs (issue 13): random sequences of every fmi2
function with hostile arguments (NULL pointers with non-zero lengths, unknown value
references, the wrong types, NaN and infinite values, booleans other than 0 and 1, steps that
are negative, NaN, huge or off the instance's time, corrupted serialized states, another
instance's pointer as a state), every status checked against the FMI 2.0 Co-Simulation state
table: a call the table forbids in every state the instance can be in must not return
fmi2OK or fmi2Warning (a "forbidden OK").

Run by tests/test_fuzz.py in child processes (a crash or a hang of this process is what the
parent detects). Standalone:

    .venv/bin/python tests/fuzz_fmi.py FMU [--seconds S] [--seed N] [--progress FILE]

prints one JSON line: sequences, calls, forbidden OKs (with the sequence seed and call that
produced the first ones).
"""
import argparse
import ctypes
import json
import math
import os
import random
import shutil
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from ctypes import (CFUNCTYPE, POINTER, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p)

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)

# FMI 2.0 Co-Simulation states (the standard's section 4.2.4), as this tracker names them
INSTANTIATED, INIT, COMPLETE, FAILED, TERMINATED, ERROR_STATE, FATAL_STATE, FREED = (
    "instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated", "error",
    "fatal", "freed")
ALIVE = {INSTANTIATED, INIT, COMPLETE, FAILED, TERMINATED, ERROR_STATE}
# where each function may return OK (the standard's state table for Co-Simulation)
ALLOWED = {
    "fmi2SetDebugLogging": ALIVE,
    "fmi2SetupExperiment": {INSTANTIATED},
    "fmi2EnterInitializationMode": {INSTANTIATED},
    "fmi2ExitInitializationMode": {INIT},
    "fmi2Terminate": {COMPLETE, FAILED},
    "fmi2Reset": ALIVE,
    "fmi2GetReal": {INIT, COMPLETE, FAILED, TERMINATED, ERROR_STATE},
    "fmi2GetInteger": {INIT, COMPLETE, FAILED, TERMINATED, ERROR_STATE},
    "fmi2GetBoolean": {INIT, COMPLETE, FAILED, TERMINATED, ERROR_STATE},
    "fmi2GetString": {INIT, COMPLETE, FAILED, TERMINATED, ERROR_STATE},
    "fmi2SetReal": {INSTANTIATED, INIT, COMPLETE},
    "fmi2SetInteger": {INSTANTIATED, INIT, COMPLETE},
    "fmi2SetBoolean": {INSTANTIATED, INIT, COMPLETE},
    "fmi2SetString": {INSTANTIATED, INIT, COMPLETE},
    "fmi2GetFMUstate": ALIVE,
    "fmi2SetFMUstate": ALIVE,
    "fmi2FreeFMUstate": ALIVE,
    "fmi2SerializedFMUstateSize": ALIVE,
    "fmi2SerializeFMUstate": ALIVE,
    "fmi2DeSerializeFMUstate": ALIVE,
    "fmi2DoStep": {COMPLETE},
    "fmi2CancelStep": set(),  # only while a step is pending: never here
    "fmi2GetStatus": {COMPLETE, FAILED, TERMINATED},
    "fmi2GetRealStatus": {COMPLETE, FAILED, TERMINATED},
    "fmi2GetIntegerStatus": {COMPLETE, FAILED, TERMINATED},
    "fmi2GetBooleanStatus": {COMPLETE, FAILED, TERMINATED},
    "fmi2GetStringStatus": {COMPLETE, FAILED, TERMINATED},
    "fmi2GetDirectionalDerivative": {INIT, COMPLETE, FAILED, TERMINATED, ERROR_STATE},
    "fmi2SetRealInputDerivatives": {INSTANTIATED, INIT, COMPLETE},
    "fmi2GetRealOutputDerivatives": {COMPLETE, FAILED, TERMINATED, ERROR_STATE},
}
# the state after an OK
AFTER = {
    "fmi2EnterInitializationMode": INIT,
    "fmi2ExitInitializationMode": COMPLETE,
    "fmi2Terminate": TERMINATED,
    "fmi2Reset": INSTANTIATED,
    "fmi2DoStep": COMPLETE,
}

# variables the fuzzer leaves alone: the Dahlquist test FMU's switch that makes fmi2DoStep
# hang on purpose (for the master's --step-timeout test)
FUZZ_SKIP = {"failure"}

LOGGER = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)
ALLOC = CFUNCTYPE(c_void_p, c_size_t, c_size_t)
FREE = CFUNCTYPE(None, c_void_p)
STEP_FINISHED = CFUNCTYPE(None, c_void_p, c_int)


class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOC), ("freeMemory", FREE),
                ("stepFinished", STEP_FINISHED), ("componentEnvironment", c_void_p)]


libc = ctypes.CDLL(None)
libc.calloc.restype = c_void_p
libc.calloc.argtypes = [c_size_t, c_size_t]
libc.free.argtypes = [c_void_p]


class Fmu:
    def __init__(self, path):
        self.dir = tempfile.mkdtemp(prefix="fuzz-fmu-")
        with zipfile.ZipFile(path) as z:
            z.extractall(self.dir)
        md = ET.parse(os.path.join(self.dir, "modelDescription.xml")).getroot()
        self.guid = md.get("guid").encode()
        ident = md.find("CoSimulation").get("modelIdentifier")
        self.lib = ctypes.CDLL(os.path.join(self.dir, "binaries", "linux64", ident + ".so"))
        self.uri = ("file://" + os.path.join(self.dir, "resources")).encode()
        self.vars = {"Real": [], "Integer": [], "Boolean": [], "String": []}
        for v in md.find("ModelVariables"):
            if v.get("name") in FUZZ_SKIP:
                continue
            for t in ("Real", "Integer", "Enumeration", "Boolean", "String"):
                if v.find(t) is not None:
                    self.vars["Integer" if t == "Enumeration" else t].append(int(v.get("valueReference")))
        self.messages = 0

        def log(env, name, status, category, message):
            self.messages += 1

        self.cb = Callbacks(LOGGER(log), ALLOC(libc.calloc), FREE(libc.free),
                            STEP_FINISHED(0), None)
        f = self.lib
        f.fmi2Instantiate.restype = c_void_p
        f.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p, POINTER(Callbacks), c_int, c_int]
        f.fmi2FreeInstance.restype = None
        f.fmi2FreeInstance.argtypes = [c_void_p]
        for name in ALLOWED:
            getattr(f, name).restype = c_int
        f.fmi2SetupExperiment.argtypes = [c_void_p, c_int, c_double, c_double, c_int, c_double]
        f.fmi2DoStep.argtypes = [c_void_p, c_double, c_double, c_int]

    def close(self):
        shutil.rmtree(self.dir, ignore_errors=True)


class Sequence:
    """One instance driven through random calls; `possible` is the set of states it can be
    in given the answers so far. The FMI 3.0 fuzzer (fuzz_fmi3.py) derives from it: the state
    tables and the FMU-state functions' names are attributes."""

    ALLOWED = ALLOWED
    AFTER = AFTER
    # the FMU-state functions (the same shapes in both standards)
    N = {"get": "fmi2GetFMUstate", "set": "fmi2SetFMUstate", "free": "fmi2FreeFMUstate",
         "size": "fmi2SerializedFMUstateSize", "serialize": "fmi2SerializeFMUstate",
         "deserialize": "fmi2DeSerializeFMUstate", "reset": "fmi2Reset",
         "terminate": "fmi2Terminate", "free_instance": "fmi2FreeInstance"}

    def __init__(self, fmu, rng, stats):
        self.f, self.rng, self.stats = fmu, rng, stats
        self.c = None
        self.possible = set()
        self.states = []  # live FMU states of this instance
        self.blobs = []  # serialized states
        self.t = 0.0

    # argument makers ---------------------------------------------------------------
    def vrs(self, kind):
        r = self.rng
        pool = self.f.vars[kind] or [0]
        n = r.choice([0, 1, 1, 2, 3, 5])
        vs = [r.choice(pool) for _ in range(n)]
        if r.random() < 0.15:
            vs.append(r.choice([9999, 2**32 - 1, max(sum(self.f.vars.values(), [0])) + 1]))
        if r.random() < 0.1 and self.f.vars["Real"] and kind != "Real":
            vs.append(r.choice(self.f.vars["Real"]))  # the wrong type
        return vs

    def array(self, ctype, values):
        if self.rng.random() < 0.05 and values:
            return None  # NULL with a non-zero length
        return (ctype * max(1, len(values)))(*values)

    def real(self):
        r = self.rng
        return r.choice([0.0, 1.0, -1.0, 1e-3, 0.5, 3.0, r.uniform(-10, 10), math.nan, math.inf,
                         -math.inf, 1e308, -1e308, 5e-324])

    def step(self):
        r = self.rng
        h = r.choice([1e-3, 1e-3, 1e-2, 1e-4, 0.0, -1e-3, math.nan, math.inf, 1e300, 20.0])
        t = self.t if r.random() < 0.85 else r.choice([self.t + 1.0, -1.0, math.nan, 1e15])
        return t, h

    # calls -------------------------------------------------------------------------
    def call(self, name, *args):
        fn = getattr(self.f.lib, name)
        status = fn(*args)
        self.stats["calls"] += 1
        if status in (OK, WARNING):
            self.stats["ok"][name] = self.stats["ok"].get(name, 0) + 1
        self.check(name, status)
        return status

    def check(self, name, status):
        if status in (OK, WARNING) and not (self.possible & self.ALLOWED[name]):
            self.stats["forbidden_ok"] += 1
            if len(self.stats["examples"]) < 5:
                self.stats["examples"].append(
                    {"seed": self.stats["seed"], "call": name, "states": sorted(self.possible)})
        if status in (OK, WARNING):
            if name in self.AFTER:
                self.possible = {self.AFTER[name]}
            elif name == self.N["set"]:
                self.possible = ALIVE - {ERROR_STATE} | self.possible
        elif status == DISCARD and name.endswith("DoStep"):
            self.possible = {FAILED}
        elif status == ERROR:
            self.possible = self.possible | {ERROR_STATE}
        elif status == FATAL:
            self.possible = {FATAL_STATE}

    def instantiate(self):
        r = self.rng
        name = r.choice([b"fuzz", b"fuzz", b"", b"  ", None])
        guid = self.f.guid if r.random() < 0.9 else r.choice([b"{wrong}", None])
        uri = self.f.uri if r.random() < 0.9 else r.choice([None, b"file:///nowhere", b"http://x"])
        fmu_type = 1 if r.random() < 0.95 else r.choice([0, 7])
        cb = ctypes.byref(self.f.cb) if r.random() < 0.97 else None
        self.stats["calls"] += 1
        c = self.f.lib.fmi2Instantiate(name, fmu_type, guid, uri, cb, 0, r.choice([0, 1, 2]))
        if c:
            self.c = c
            self.possible = {INSTANTIATED}
        return c

    def run(self, length):
        if not self.instantiate():
            return
        r = self.rng
        for _ in range(length):
            if self.c is None:
                return
            self.random_call(r.random())
        self.free()

    def free(self):
        if self.c is not None:
            for s in self.states:
                p = c_void_p(s)
                getattr(self.f.lib, self.N["free"])(c_void_p(self.c), ctypes.byref(p))
            getattr(self.f.lib, self.N["free_instance"])(c_void_p(self.c))
            self.stats["calls"] += 1
            self.c = None

    def random_call(self, x):
        r, f, c = self.rng, self.f, c_void_p(self.c)
        # a bias towards the calls that move the state machine forward
        if x < 0.08:
            self.call("fmi2SetupExperiment", c, r.choice([0, 1]), self.real(), r.choice([0.0, 0.0, 1.0, math.nan, 1e15]),
                      r.choice([0, 1]), r.choice([10.0, 1e-3, math.nan, -1.0]))
        elif x < 0.14:
            self.call("fmi2EnterInitializationMode", c)
        elif x < 0.20:
            self.call("fmi2ExitInitializationMode", c)
        elif x < 0.40:
            t, h = self.step()
            if self.call("fmi2DoStep", c, t, h, r.choice([0, 1])) in (OK, WARNING):
                self.t = t + h
        elif x < 0.48:
            kind = r.choice(["Real", "Integer", "Boolean", "String"])
            vs = self.vrs(kind)
            vr = self.array(c_uint, vs)
            out = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p}[kind]
            vals = self.array(out, [out()] * len(vs)) if kind != "String" else (c_char_p * max(1, len(vs)))()
            self.call(f"fmi2Get{kind}", c, vr, c_size_t(len(vs)), vals)
        elif x < 0.60:
            kind = r.choice(["Real", "Integer", "Boolean", "String"])
            vs = self.vrs(kind)
            vr = self.array(c_uint, vs)
            if kind == "Real":
                vals = self.array(c_double, [self.real() for _ in vs])
            elif kind == "Integer":
                vals = self.array(c_int, [r.choice([0, 1, 2, -1, 7, 2**31 - 1]) for _ in vs])
            elif kind == "Boolean":
                vals = self.array(c_int, [r.choice([0, 1, 1, 2, -1]) for _ in vs])
            else:
                vals = (c_char_p * max(1, len(vs)))(*[r.choice([b"x", b"", None, "\u00e9".encode()]) for _ in vs])
            self.call(f"fmi2Set{kind}", c, vr, c_size_t(len(vs)), vals)
        elif x < 0.85 and self.state_call(x):
            pass
        elif x < 0.88:
            self.call("fmi2Terminate", c)
        elif x < 0.91:
            if self.call("fmi2Reset", c) in (OK, WARNING):
                self.t = 0.0
        elif x < 0.94:
            cats = (c_char_p * 2)(r.choice([b"logAll", b"logEvents", b"nonsense", None]), b"logStatusError")
            self.call("fmi2SetDebugLogging", c, r.choice([0, 1]), c_size_t(r.choice([0, 1, 2])), cats if r.random() < 0.9 else None)
        elif x < 0.97:
            name = r.choice(["fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus"])
            out = {"fmi2GetStatus": c_int, "fmi2GetRealStatus": c_double, "fmi2GetIntegerStatus": c_int,
                   "fmi2GetBooleanStatus": c_int, "fmi2GetStringStatus": c_char_p}[name]()
            self.call(name, c, r.choice([0, 1, 2, 3, 4, 9]), ctypes.byref(out) if r.random() < 0.9 else None)
        elif x < 0.98:
            self.call("fmi2CancelStep", c)
        elif x < 0.99:
            vr = (c_uint * 1)(0)
            d = (c_double * 1)(0.0)
            self.call(r.choice(["fmi2GetDirectionalDerivative"]), c, vr, c_size_t(1), vr, c_size_t(1), d, d)
        else:
            self.free()

    def state_call(self, x):
        """Get, set, serialise, deserialise (corrupted too) and free FMU states, for `x` in
        [0.60, 0.85); False when there was nothing to call (no state, no serialised one): the
        caller's choice goes on as if `x` had not matched."""
        r, c, N = self.rng, c_void_p(self.c), self.N
        if x < 0.66:
            p = c_void_p(r.choice(self.states) if self.states and r.random() < 0.3 else None)
            if self.call(N["get"], c, ctypes.byref(p)) in (OK, WARNING) and p.value and p.value not in self.states:
                self.states.append(p.value)
            return True
        elif x < 0.72:
            choice = r.random()
            if choice < 0.6 and self.states:
                s = c_void_p(r.choice(self.states))
            elif choice < 0.8:
                s = c_void_p(None)
            else:
                s = c_void_p(self.c)  # the instance itself, not a state
            self.call(N["set"], c, s)
            return True
        elif x < 0.76 and self.states:
            s = r.choice(self.states)
            size = c_size_t(0)
            if self.call(N["size"], c, c_void_p(s), ctypes.byref(size)) in (OK, WARNING):
                n = size.value if r.random() < 0.9 else max(0, size.value - r.randint(1, 8))
                buf = (ctypes.c_char * max(1, n))()
                if self.call(N["serialize"], c, c_void_p(s), buf, c_size_t(n)) in (OK, WARNING):
                    self.blobs.append(bytes(buf)[:n])
            return True
        elif x < 0.82 and self.blobs:
            data = bytearray(r.choice(self.blobs))
            mode = r.random()
            if mode < 0.4 and data:
                for _ in range(r.randint(1, 4)):
                    data[r.randrange(len(data))] ^= 1 << r.randrange(8)
            elif mode < 0.55:
                data = data[: r.randrange(len(data) + 1)]
            elif mode < 0.65:
                data += bytes(r.randrange(256) for _ in range(r.randint(1, 16)))
            p = c_void_p(None)
            buf = (ctypes.c_char * max(1, len(data))).from_buffer_copy(bytes(data) or b"\0")
            if self.call(N["deserialize"], c, buf, c_size_t(len(data)), ctypes.byref(p)) in (OK, WARNING) and p.value:
                if p.value not in self.states:
                    self.states.append(p.value)
            return True
        elif x < 0.85 and self.states:
            s = self.states.pop(r.randrange(len(self.states)))
            p = c_void_p(s)
            self.call(N["free"], c, ctypes.byref(p))

            return True
        return False

def main(fmu_class=Fmu, sequence_class=Sequence):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fmu")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--progress", help="file the current sequence seed is written to")
    args = ap.parse_args()
    fmu = fmu_class(args.fmu)
    stats = {"fmu": os.path.basename(args.fmu), "sequences": 0, "calls": 0, "forbidden_ok": 0,
             "examples": [], "seed": args.seed, "ok": {}}
    end = time.monotonic() + args.seconds
    seed = args.seed
    while time.monotonic() < end:
        stats["seed"] = seed
        if args.progress:
            with open(args.progress, "w") as p:
                p.write(str(seed))
        rng = random.Random(seed)
        sequence_class(fmu, rng, stats).run(rng.randint(1, 60))
        stats["sequences"] += 1
        seed += 1
    stats["log_messages"] = fmu.messages
    del stats["seed"]
    print(json.dumps(stats))
    fmu.close()


if __name__ == "__main__":
    sys.exit(main())
