"""Shared fixtures: where the built FMUs are, and an fmpy instance with a capturing logger."""
import os
import pathlib
import shutil
import tempfile

import numpy as np
import pytest
from fmpy import read_model_description, extract, calloc, free
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
)

ROOT = pathlib.Path(__file__).resolve().parent.parent
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
PRODUCT_FMUS = ["water", "arm", "planner"]
TEST_FMUS = ["dahlquist", "mass", "table"]


def fmu_path(name, standard="2.0"):
    """The built FMU `name` (`standard` "3.0": its FMI 3.0 twin in target/fmu3, test-fmu3)."""
    sub = "fmu" if name in PRODUCT_FMUS else "test-fmu"
    if standard == "3.0":
        sub += "3"
    p = TARGET / sub / f"{name}.fmu"
    if not p.is_file():
        pytest.fail(f"{p} is missing: run scripts/build-fmus.sh first")
    return str(p)


def fmu3_path(name):
    return fmu_path(name, "3.0")


class Captured:
    """An FMU2Slave whose log messages are kept in `messages` as (status, category, text)."""

    def __init__(self, name, guid=None, unzip_dir=None, instance_name="test"):
        path = fmu_path(name)
        self.md = read_model_description(path)
        self.dir = unzip_dir or extract(path)
        self.messages = []

        def logger(env, instance, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks = cb
        self.fmu = FMU2Slave(
            guid=guid or self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}

    def items(self, name):
        """The items of the enumeration variable `name` as its model description declares
        them: {item name: value}."""
        v = next(v for v in self.md.modelVariables if v.name == name)
        assert v.type == "Enumeration", f"{name} is {v.type}, not an Enumeration"
        return {i.name: int(i.value) for i in v.declaredType.items}

    def instantiate(self):
        self.fmu.instantiate(callbacks=self.callbacks)
        return self

    def init(self, start=0.0, stop=None):
        self.fmu.setupExperiment(startTime=start, stopTime=stop)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def errors(self):
        return [m for s, c, m in self.messages if s >= 3]

    def close(self):
        try:
            self.fmu.freeInstance()
        except Exception:
            pass
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.fixture
def captured():
    made, make = made_by(Captured)
    yield make
    for c in made:
        c.close()


class Captured3(Captured):
    """Captured's FMI 3.0 twin: an FMU3Slave of the FMI 3.0 FMU `name` (target/fmu3), its log
    messages in `messages`; `errors` and `close` are Captured's."""

    def __init__(self, name, token=None, instance_name="test3"):
        path = fmu3_path(name)
        self.md = read_model_description(path)
        self.dir = extract(path)
        self.messages = []

        def log(env, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.log = fmi3LogMessageCallback(log)
        self.fmu = FMU3Slave(
            guid=token or self.md.instantiationToken,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.var = {v.name: v for v in self.md.modelVariables}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}

    def instantiate(self, **kw):
        self.fmu.instantiate(logMessage=self.log, **kw)
        return self

    def init(self, start=0.0, stop=None):
        # FMI 3.0 has no fmi3SetupExperiment: the times go with initialisation
        self.fmu.enterInitializationMode(startTime=start, stopTime=stop)
        self.fmu.exitInitializationMode()
        return self


def made_by(cls):
    """A fixture's factory of `cls` instances, each closed at the test's end."""
    made = []

    def make(name, **kw):
        c = cls(name, **kw)
        made.append(c)
        return c

    return made, make


@pytest.fixture
def captured3():
    made, make = made_by(Captured3)
    yield make
    for c in made:
        c.close()


def quat_mul(a, b):
    """Hamilton product of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1*w2 - x1*x2 - y1*y2 - z1*z2, w1*x2 + x1*w2 + y1*z2 - z1*y2,
                     w1*y2 - x1*z2 + y1*w2 + z1*x2, w1*z2 + x1*y2 - y1*x2 + z1*w2])
