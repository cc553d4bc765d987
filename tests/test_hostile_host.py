"""Issue 13's findings, each a regression test: a host that asks for unbounded work, passes
corrupted states, one FMU's instance to another, frees an instance from a callback, hands
the importer a zip bomb, or passes blank names and non-0/1 booleans, gets a refusal with a
logged reason, and nothing crashes or hangs."""
import ctypes
import math
import os
import shutil
import struct
import subprocess
import time
import zipfile

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2CallbackLoggerTYPE

from conftest import PRODUCT_FMUS, TARGET, TEST_FMUS, Captured, fmu_path

SKIPSIM = TARGET / "release" / "skipsim"
ALL = PRODUCT_FMUS + TEST_FMUS


def fnv1a(data):
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


@pytest.mark.parametrize("name", ["arm", "planner"])
def test_a_huge_step_is_discarded_at_once_with_the_longest_allowed(captured, name):
    # finding 1: DoStep(0, 1e300) never returned (the arm took 10 s for h = 100)
    c = captured(name).instantiate().init()
    for h in (1e300, 1e4, 100.0):
        start = time.monotonic()
        with pytest.raises(Exception):
            c.fmu.doStep(0.0, h)
        assert time.monotonic() - start < 1.0, f"h = {h} took {time.monotonic() - start} s"
        assert any("at most 10000 per fmi2DoStep" in m for _, _, m in c.messages), c.messages
        c.messages.clear()
        # fmi2Discard leaves the instance in stepFailed: a fresh one for the next size
        c.close()
        c = captured(name).instantiate().init()
    # a step within the bound works
    c.fmu.doStep(0.0, 1e-3)


@pytest.mark.parametrize("name", ALL)
def test_a_step_that_cannot_advance_the_time_is_refused(captured, name):
    # finding 1: with start time 1e15 and h = 1e-3 every FMU returned OK while its time stood
    c = captured(name).instantiate().init(start=1e15)
    with pytest.raises(Exception):
        c.fmu.doStep(1e15, 1e-3)
    assert any("cannot advance the time" in m for m in c.errors()), c.messages


def fmi_status(call, *args):
    """The fmi2Status of an fmpy call (fmpy raises on fmi2Error and worse)."""
    try:
        call(*args)
        return 0
    except FMICallException as e:
        return e.status


def state_bytes(c):
    s = c.fmu.getFMUstate()
    data = bytes(c.fmu.serializeFMUstate(s))
    c.fmu.freeFMUstate(s)
    return data


def body_offset(data):
    header_end = data.index(b"\0") + 1  # "skipsim-fmi2-state-v2\0"
    guid_end = data.index(b"\0", header_end) + 1
    return guid_end + 16


@pytest.mark.parametrize("name", ["water", "arm", "dahlquist"])
def test_every_corrupted_state_is_refused(captured, name):
    # finding 2: about 80 % of single-byte corruptions of the body were accepted
    c = captured(name).instantiate().init()
    c.fmu.doStep(0.0, 1e-3)
    good = state_bytes(c)
    body = body_offset(good)
    step = max(1, (len(good) - body) // 300)
    tried = refused = 0
    for i in range(body, len(good), step):
        bad = bytearray(good)
        bad[i] ^= 0x5A
        tried += 1
        try:
            s = c.fmu.deSerializeFMUstate(bytes(bad))
            c.fmu.freeFMUstate(s)
        except Exception:
            refused += 1
    assert refused == tried, f"{tried - refused} of {tried} corrupted states accepted"
    for bad, why in [
        (good + b"junk", "bytes follow"),
        (good[:-3], "bytes follow"),
        (good[: body - 10], "truncated"),
    ]:
        c.messages.clear()
        with pytest.raises(Exception):
            c.fmu.deSerializeFMUstate(bad)
        assert any(why in m for m in c.errors()), (why, c.messages)
    # the good state still restores
    s = c.fmu.deSerializeFMUstate(good)
    c.fmu.setFMUstate(s)
    c.fmu.freeFMUstate(s)
    c.fmu.doStep(1e-3, 1e-3)


def test_a_state_with_a_valid_checksum_but_a_bad_parameter_is_refused(captured):
    # finding 2: a restored parameter bypassed every range check (NaN, -inf, 9e307)
    c = captured("water").instantiate()
    rho = c.vr["rho"]
    marker = 1234.5678
    c.fmu.setReal([rho], [marker])
    c.init()
    good = state_bytes(c)
    packed = struct.pack("<d", marker)
    # in the variable store and in the model's own copy
    assert good.count(packed) >= 1, "the parameter's bytes are in the state"
    body = body_offset(good)
    for bad_value, why in [(math.nan, "not a finite number"), (9e307, "outside its range")]:
        forged = bytearray(good.replace(packed, struct.pack("<d", bad_value)))
        forged[body - 8 : body] = struct.pack("<Q", fnv1a(forged[body:]))
        c.messages.clear()
        with pytest.raises(Exception):
            c.fmu.deSerializeFMUstate(bytes(forged))
        assert any("the state is refused" in m and why in m for m in c.errors()), c.messages


def test_one_fmus_instance_passed_to_another_fmu_is_refused(captured):
    # finding 3: the same magic word in every FMU: fmi2GetReal answered with the other
    # model's value (the mass FMU's fmi2GetReal read `x` of a Dahlquist instance: OK, 1.0)
    # and fmi2FreeInstance corrupted the heap
    owner = captured("dahlquist").instantiate().init()
    other = captured("mass").instantiate().init()
    value = (ctypes.c_double * 1)()
    vr = (ctypes.c_uint * 1)(owner.vr["x"])
    got = fmi_status(other.fmu.fmi2GetReal, owner.fmu.component, vr, 1, value)
    assert got == 3, f"fmi2GetReal on another FMU's instance: status {got}"
    other.fmu.fmi2FreeInstance(owner.fmu.component)  # ignored (the tag), no crash
    # both still work
    assert owner.fmu.getReal([owner.vr["x"]])[0] == 1.0
    owner.fmu.doStep(0.0, 1e-3)
    other.fmu.doStep(0.0, 1e-3)


def test_a_logger_that_frees_the_instance_it_logs_for_does_not_crash(tmp_path):
    # finding 4: fmi2FreeInstance from the logger inside ExitInitializationMode crashed the
    # planner; now the free waits until the call returns
    c = Captured("planner")
    freed = []

    def logger(env, instance, status, category, message):
        c.messages.append((status, category.decode(), message.decode()))
        if not freed:
            freed.append(True)
            c.fmu.fmi2FreeInstance(c.fmu.component)
            # and another call from the callback: refused (re-entrant)
            value = (ctypes.c_double * 1)()
            vr = (ctypes.c_uint * 1)(c.vr["release.speed"])
            c.reentrant_status = fmi_status(c.fmu.fmi2GetReal, c.fmu.component, vr, 1, value)

    c.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    c.fmu.instantiate(callbacks=c.callbacks, loggingOn=True)
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    try:
        c.fmu.exitInitializationMode()
    except Exception:
        pass
    assert freed, "the planner logged during initialisation"
    assert c.reentrant_status == 3
    assert any("re-entrant" in m for _, _, m in c.messages), c.messages
    c.fmu.component = None  # freed by the FMU when the call returned
    shutil.rmtree(c.dir, ignore_errors=True)


def check(path, **env):
    e = dict(os.environ, **{k: str(v) for k, v in env.items()})
    return subprocess.run([str(SKIPSIM), "check", str(path)], capture_output=True, text=True, env=e)


def repack(tmp_path, name, extra):
    """water.fmu with `extra(zip)` adding entries."""
    out = tmp_path / name
    with zipfile.ZipFile(fmu_path("water")) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item.filename))
        extra(dst)
    return out


def test_the_importer_refuses_zip_bombs_escaping_paths_and_symlinks(tmp_path):
    # finding 5: a 1.4 MB FMU expanding to 1 GB of zeros was unpacked silently
    zeros = b"\0" * (1 << 20)

    def bomb(z):
        with z.open("resources/zeros.bin", "w") as f:
            for _ in range(40):
                f.write(zeros)

    fmu = repack(tmp_path, "bomb.fmu", bomb)
    assert fmu.stat().st_size < 2 << 20
    r = check(fmu)
    assert r.returncode != 0 and "expands more than 200 times" in r.stderr, r.stderr
    r = check(fmu, SKIPSIM_UNPACK_MAX_RATIO=100000, SKIPSIM_UNPACK_MAX_MB=20)
    assert r.returncode != 0 and "past 20 MB unpacked" in r.stderr, r.stderr
    r = check(fmu, SKIPSIM_UNPACK_MAX_RATIO=100000)
    assert r.returncode == 0, r.stderr  # within the limits it loads

    escaping = repack(tmp_path, "escape.fmu", lambda z: z.writestr("../../evil.txt", "x"))
    r = check(escaping)
    assert r.returncode != 0 and "leaves the archive's folder" in r.stderr, r.stderr
    assert not (tmp_path.parent / "evil.txt").exists()

    def symlink(z):
        info = zipfile.ZipInfo("resources/link")
        info.external_attr = (0o120777 << 16)
        z.writestr(info, "/etc/passwd")

    r = check(repack(tmp_path, "symlink.fmu", symlink))
    assert r.returncode != 0 and "symbolic link" in r.stderr, r.stderr


def test_a_blank_instance_name_is_refused():
    # finding 6
    c = Captured("water", instance_name="  ")
    with pytest.raises(Exception):
        c.instantiate()
    assert any("instanceName is empty" in m for _, _, m in c.messages), c.messages
    shutil.rmtree(c.dir, ignore_errors=True)


def test_a_boolean_other_than_0_or_1_is_refused(captured):
    # finding 6: fmi2Boolean 2 was taken as true silently
    c = captured("arm").instantiate()
    vr = (ctypes.c_uint * 1)(c.vr["limits"])
    value = (ctypes.c_int * 1)(2)
    assert fmi_status(c.fmu.fmi2SetBoolean, c.fmu.component, vr, 1, value) == 3
    assert any("fmi2Boolean value 2 refused" in m for m in c.errors()), c.messages
    c.fmu.setBoolean([c.vr["limits"]], [True])


def test_the_arms_declared_q0_range_is_what_it_accepts(captured):
    # finding 6: q0 was declared in [-3.1, 3.1] while joint 2 stops at 2.09 rad
    c = captured("arm").instantiate()
    for i in range(1, 8):
        v = next(v for v in c.md.modelVariables if v.name == f"q0[{i}]")
        lo, hi = float(v.min), float(v.max)
        assert lo == -hi and hi < 3.06
        # the most extreme declared posture of this joint, the others at the default
        c.fmu.setReal([v.valueReference], [hi * 0.9999999])
    c.init()
    c.fmu.doStep(0.0, 1e-3)
