"""Shared fixtures: where the built FMUs are, and an fmpy instance with a capturing logger."""
import os
import pathlib
import shutil
import tempfile

import numpy as np
import pytest
from fmpy import read_model_description, extract, calloc, free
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


def fmu_path(name):
    sub = "fmu" if name in PRODUCT_FMUS else "test-fmu"
    p = TARGET / sub / f"{name}.fmu"
    if not p.is_file():
        pytest.fail(f"{p} is missing: run scripts/build-fmus.sh first")
    return str(p)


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
    made = []

    def make(name, **kw):
        c = Captured(name, **kw)
        made.append(c)
        return c

    yield make
    for c in made:
        c.close()


def quat_mul(a, b):
    """Hamilton product of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1*w2 - x1*x2 - y1*y2 - z1*z2, w1*x2 + x1*w2 + y1*z2 - z1*y2,
                     w1*y2 - x1*z2 + y1*w2 + z1*x2, w1*z2 + x1*y2 - y1*x2 + z1*w2])
