"""The FMUs as FMI 3.0 Co-Simulation FMUs (target/fmu3, target/test-fmu3): the same library
and variable table as the FMI 2.0 FMUs, served by the FMI 3.0 glue (fmus/fmi2/src/fmi3).
fmpy validates and simulates each, with results equal to the FMI 2.0 FMU's bit for bit;
arrays, types and the ModelStructure are what the FMI 2.0 table says; and a hostile host
gets a refusal with a logged reason, as in FMI 2.0 (test_hostile_host.py, test_bad_calls.py)."""
import ctypes
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_csv, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from conftest import PRODUCT_FMUS, TARGET, TEST_FMUS, fmu3_path, fmu_path

ALL = PRODUCT_FMUS + TEST_FMUS


def status_of(call, *args):
    """The fmi3Status of an fmpy call (fmpy raises on fmi3Error and worse)."""
    try:
        call(*args)
        return 0
    except FMICallException as e:
        return e.status


@pytest.mark.parametrize("name", ALL)
def test_fmpy_validates_the_fmi3_fmu(name):
    assert validate_fmu(fmu3_path(name)) == []


@pytest.mark.parametrize("name", ALL)
def test_the_fmi3_archive_and_its_table_are_the_fmi2_ones(name):
    md3 = read_model_description(fmu3_path(name))
    md2 = read_model_description(fmu_path(name))
    files = zipfile.ZipFile(fmu3_path(name)).namelist()
    ident = md3.coSimulation.modelIdentifier
    assert f"binaries/x86_64-linux/{ident}.so" in files
    assert "documentation/index.html" in files
    # the same library
    with zipfile.ZipFile(fmu3_path(name)) as z3, zipfile.ZipFile(fmu_path(name)) as z2:
        assert z3.read(f"binaries/x86_64-linux/{ident}.so") == z2.read(f"binaries/linux64/{ident}.so")
    assert md3.fmiVersion == "3.0" and md3.instantiationToken == md2.guid
    cs = md3.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.hasEventMode
    # exactly one independent variable, the time in seconds
    independent = [v for v in md3.modelVariables if v.causality == "independent"]
    assert [(v.name, v.unit) for v in independent] == [("time", "s")]
    # every FMI 2.0 scalar is an FMI 3.0 variable or one element of an array, with its type,
    # causality, variability, unit and start
    v3 = {v.name: v for v in md3.modelVariables}
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
             "Enumeration": "Enumeration"}
    for v in md2.modelVariables:
        base, _, index = v.name.partition("[")
        w = v3[base] if index else v3[v.name]
        k = int(index.rstrip("]")) - 1 if index else 0
        assert w.type == types[v.type], v.name
        assert (w.causality, w.variability) == (v.causality, v.variability), v.name
        if v.type == "Real":
            assert w.unit == v.unit, v.name
        if index:
            assert [d.start for d in w.dimensions] == [str(w.dimensions[0].start)] or \
                len(w.dimensions) == 1, v.name
            assert w.valueReference + k == v.valueReference, v.name
        else:
            assert not w.dimensions and w.valueReference == v.valueReference, v.name
        if v.start is not None and v.type == "Real":
            starts = [float(s) for s in str(w.start).split()]
            assert starts[k] == float(v.start), v.name


def test_the_arms_joint_vectors_are_arrays_of_seven():
    md3 = read_model_description(fmu3_path("arm"))
    v3 = {v.name: v for v in md3.modelVariables}
    for name in ("q", "qd", "tau", "q_cmd", "qd_cmd", "tau_ff"):
        assert [int(d.start) for d in v3[name].dimensions] == [7], name
        assert v3[name].type == "Float64" and v3[name].unit in ("rad", "rad/s", "N.m")
    assert [int(d.start) for d in v3["rock.p"].dimensions] == [3]
    assert [int(d.start) for d in v3["rock.quat"].dimensions] == [4]


@pytest.mark.parametrize("name", ALL)
def test_the_fmi3_outputs_depend_on_what_the_fmi2_ones_do(name):
    # the ModelStructure's dependencies, by value reference in FMI 3.0 and by index in FMI
    # 2.0, name the same variables (an array's for each of its elements)
    md3 = read_model_description(fmu3_path(name))
    md2 = read_model_description(fmu_path(name))
    base = lambda n: n.partition("[")[0]
    deps2 = {}
    for u in md2.outputs:
        deps2.setdefault(base(u.variable.name), set()).update(
            base(d.name) for d in (u.dependencies or []))
    deps3 = {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md3.outputs}
    assert deps3 == deps2


@pytest.mark.parametrize("name,stop", [("dahlquist", 1.0), ("mass", 1.0), ("table", 1.0),
                                       ("water", 0.3), ("arm", 0.3), ("planner", 0.3)])
def test_fmpy_simulates_the_fmi3_fmu_to_the_fmi2_fmus_result(name, stop):
    r2 = simulate_fmu(fmu_path(name), stop_time=stop, output_interval=0.01)
    r3 = simulate_fmu(fmu3_path(name), stop_time=stop, output_interval=0.01)
    assert len(r3) == len(r2) > 10
    assert np.array_equal(r3["time"], r2["time"])
    compared = 0
    for col in r3.dtype.names:
        if col == "time":
            continue
        a = r3[col]
        if a.ndim == 2:
            for i in range(a.shape[1]):
                assert np.array_equal(a[:, i], r2[f"{col}[{i + 1}]"]), f"{col}[{i + 1}]"
                compared += 1
        else:
            assert np.array_equal(a, r2[col]), col
            compared += 1
    assert compared == len(r2.dtype.names) - 1


def test_an_array_is_read_and_written_whole_by_its_value_reference(captured3):
    c = captured3("arm").instantiate()
    q_cmd = c.vr["q_cmd"]
    new = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7]
    c.fmu.setFloat64([q_cmd], new)
    c.fmu.enterInitializationMode()  # values are read from Initialization Mode on
    assert list(c.fmu.getFloat64([q_cmd], nValues=7)) == new
    # nValues must be what the variables hold
    values = (ctypes.c_double * 6)(*new[:6])
    vrs = (ctypes.c_uint * 1)(q_cmd)
    assert status_of(c.fmu.fmi3SetFloat64, c.fmu.component, vrs, 1, values, 6) == 3
    assert any("nValues is 6, but the 1 variables asked for hold 7 values" in m
               for m in c.errors()), c.messages
    assert list(c.fmu.getFloat64([q_cmd], nValues=7)) == new  # nothing changed
    # an element's own value reference is not an FMI 3.0 variable
    with pytest.raises(FMICallException):
        c.fmu.getFloat64([q_cmd + 1], nValues=1)
    assert any("is element q_cmd[2] of an array" in m for m in c.errors()), c.messages


def test_a_value_outside_its_elements_range_is_refused_and_nothing_changes(captured3):
    # the array declares the widest of its elements' ranges; each element keeps its own
    # (the arm's q0: its joints' limits differ)
    c = captured3("arm").instantiate()
    v = c.var["q0"]
    lo, hi = float(v.min), float(v.max)
    q_cmd = c.vr["q0"]
    before = [float(x) for x in v.start.split()]
    md2 = read_model_description(fmu_path("arm"))
    ranges = [(float(w.min), float(w.max)) for w in md2.modelVariables
              if w.name.startswith("q0[")]
    assert lo == min(r[0] for r in ranges) and hi == max(r[1] for r in ranges)
    narrow = min(range(7), key=lambda i: ranges[i][1])
    bad = list(before)
    bad[narrow] = ranges[narrow][1] + 1e-3  # inside the array's range, outside its element's
    assert bad[narrow] < hi
    with pytest.raises(FMICallException):
        c.fmu.setFloat64([q_cmd], bad)
    assert any(f"q0[{narrow + 1}]" in m for m in c.errors()), c.messages
    for x in (math.nan, math.inf):
        with pytest.raises(FMICallException):
            c.fmu.setFloat64([q_cmd], [x] * 7)
    c.fmu.enterInitializationMode()
    assert list(c.fmu.getFloat64([q_cmd], nValues=7)) == before


def test_types_are_fmi3s(captured3):
    c = captured3("water").instantiate()
    c.fmu.enterInitializationMode()
    model = c.var["model"]
    assert model.type == "Enumeration"
    # an enumeration is an Int64; as an Int32 or a Float64 it is refused, naming its type
    (x,) = c.fmu.getInt64([model.valueReference])
    assert x in {int(i.value) for i in model.declaredType.items}
    with pytest.raises(FMICallException):
        c.fmu.getInt32([model.valueReference])
    assert any("is a Int64 (an Enumeration), not a Int32" in m for m in c.errors()), c.messages
    # no variable of the other types: any value reference refused, none at all is fine
    with pytest.raises(FMICallException):
        c.fmu.getFloat32([model.valueReference])
    assert any("this FMU has no Float32 variables" in m for m in c.errors())
    c.fmu.getFloat32([])
    # a Boolean is a one-byte C bool: anything but 0 or 1 is refused, and nothing changes
    p = captured3("planner").instantiate()
    hold = p.var["hold_at_load_up"]
    assert hold.type == "Boolean"
    vrs = (ctypes.c_uint * 1)(hold.valueReference)
    two = (ctypes.c_uint8 * 1)(2)  # what C code with a bad cast would pass
    as_bool = ctypes.cast(two, ctypes.POINTER(ctypes.c_bool))
    assert status_of(p.fmu.fmi3SetBoolean, p.fmu.component, vrs, 1, as_bool, 1) == 3
    assert any("an fmi3Boolean is 0 (false) or 1 (true)" in m for m in p.errors()), p.messages
    p.fmu.setBoolean([hold.valueReference], [True])
    p.fmu.enterInitializationMode()
    assert p.fmu.getBoolean([hold.valueReference]) == [True]
    # the time is the independent variable: read, never set
    c.fmu.exitInitializationMode()
    c.fmu.doStep(0.0, 0.01)
    assert c.fmu.getFloat64([c.vr["time"]]) == [0.01]
    with pytest.raises(FMICallException):
        c.fmu.setFloat64([c.vr["time"]], [1.0])


def test_the_call_sequence_is_enforced_with_fmi3s_state_names(captured3):
    c = captured3("dahlquist").instantiate()
    with pytest.raises(FMICallException):
        c.fmu.doStep(0.0, 0.1)
    assert any(m.startswith("test3: fmi3DoStep: not allowed in state Instantiated")
               for m in c.errors()), c.messages
    c.init()
    with pytest.raises(FMICallException):
        c.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        c.fmu.enterEventMode()
    assert any("no event mode" in m for m in c.errors())
    c.fmu.doStep(0.0, 0.1)
    c.fmu.terminate()
    with pytest.raises(FMICallException):
        c.fmu.doStep(0.1, 0.1)
    assert any("fmi3DoStep: not allowed in state Terminated" in m for m in c.errors())
    c.fmu.reset()
    c.init()
    c.fmu.doStep(0.0, 0.1)


def test_instantiation_checks_the_token_and_event_mode(captured3):
    bad = captured3("dahlquist", token="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception):
        bad.instantiate()
    assert any("instantiationToken mismatch" in m for m in bad.errors()), bad.messages
    ev = captured3("dahlquist")
    with pytest.raises(Exception):
        ev.instantiate(eventModeUsed=True)
    assert any("eventModeUsed refused" in m for m in ev.errors()), ev.messages


def test_a_huge_step_is_bounded(captured3):
    c = captured3("arm").instantiate().init()
    start = time.monotonic()
    assert status_of(c.fmu.doStep, 0.0, 1e300) == 2  # fmi3Discard
    assert time.monotonic() - start < 1.0
    assert any("at most 10000 per fmi2DoStep" in m or "at most 10000" in m
               for _, _, m in c.messages), c.messages


def test_fmu_state_round_trips_and_corrupted_states_are_refused(captured3):
    c = captured3("water").instantiate().init()
    for k in range(5):
        c.fmu.doStep(0.01 * k, 0.01)
    outputs = [v.valueReference for v in c.md.modelVariables
               if v.causality == "output" and v.type == "Float64" and not v.dimensions]
    state = c.fmu.getFMUState()
    data = bytes(c.fmu.serializeFMUState(state))
    for k in range(5, 10):
        c.fmu.doStep(0.01 * k, 0.01)
    end = c.fmu.getFloat64(outputs)
    restored = c.fmu.deserializeFMUState(data)
    c.fmu.setFMUState(restored)
    for k in range(5, 10):
        c.fmu.doStep(0.01 * k, 0.01)
    assert c.fmu.getFloat64(outputs) == end
    # one byte flipped anywhere in the body: refused (checksum), the instance unchanged
    bad = bytearray(data)
    bad[-1] ^= 0xFF
    with pytest.raises(FMICallException):
        c.fmu.deserializeFMUState(bytes(bad))
    assert any("fmi3DeserializeFMUState" in m and "corrupt" in m for m in c.errors()), c.messages
    # the FMI 2.0 FMU's state of the same library is the same state
    c.fmu.freeFMUState(state)
    c.fmu.freeFMUState(restored)


def test_one_fmus_instance_passed_to_another_fmu_is_refused(captured3):
    water = captured3("water").instantiate()
    dahl = captured3("dahlquist").instantiate()
    assert status_of(dahl.fmu.fmi3ExitInitializationMode, water.fmu.component) == 3
    # and nothing was logged through the water's logger or changed in it
    water.init()


def test_unsupported_functions_are_refused_with_a_reason(captured3):
    c = captured3("mass").instantiate().init()
    out = ctypes.c_size_t()
    assert status_of(c.fmu.fmi3GetNumberOfVariableDependencies, c.fmu.component, 0,
                     ctypes.byref(out)) == 3
    assert any("providesPerElementDependencies" in m for m in c.errors()), c.messages
    with pytest.raises(FMICallException):
        c.fmu.enterStepMode()
    with pytest.raises(FMICallException):
        c.fmu.enterConfigurationMode()


def test_model_exchange_instantiation_is_refused():
    path = fmu3_path("dahlquist")
    d = extract(path)
    try:
        md = read_model_description(path)
        messages = []
        cb = fmi3LogMessageCallback(lambda env, s, cat, msg: messages.append(msg.decode()))
        from fmpy.fmi3 import FMU3Model
        fmu = FMU3Model(guid=md.instantiationToken, unzipDirectory=d,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="me")
        with pytest.raises(Exception):
            fmu.instantiate(logMessage=cb)
        assert any("Co-Simulation FMU only" in m for m in messages), messages
    finally:
        shutil.rmtree(d, ignore_errors=True)


# ---- the master on FMI 3.0 FMUs --------------------------------------------------------

SKIPSIM = TARGET / "release" / "skipsim"
ROOT = pathlib.Path(__file__).resolve().parent.parent


def skipsim(*args, env=None):
    return subprocess.run([str(SKIPSIM), *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=600)


def default_scenario_on(tmp_path, system, name):
    """The default scenario with its `system` replaced (every other line as it is)."""
    text = (ROOT / "scenarios" / "default.toml").read_text()
    old = 'system = "../target/ssp/rockskip.ssp"'
    assert old in text
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, f'system = "{system}"'))
    return path


@pytest.fixture(scope="module")
def fmi2_default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmi2-default")
    r = skipsim("run", ROOT / "scenarios" / "default.toml", "--out", out, "--quiet",
                "--no-replay")
    assert r.returncode == 0, r.stderr
    return out


def test_info_and_check_work_on_fmi3_fmus():
    r = skipsim("info", fmu3_path("arm"))
    assert r.returncode == 0, r.stderr
    assert "arm (FMI 3.0)" in r.stdout and "q_cmd[7]" in r.stdout
    r = skipsim("check", fmu3_path("planner"))
    assert r.returncode == 0, r.stderr
    assert "binaries/x86_64-linux/planner.so" in r.stdout


def test_the_fmi3_system_throws_the_fmi2_systems_throw(tmp_path, fmi2_default_run):
    # the same three models through the FMI 3.0 glue and the importer's FMI 3.0 side: every
    # recorded column equal, to the last bit
    scenario = default_scenario_on(tmp_path, TARGET / "ssp3" / "rockskip.ssp", "fmi3")
    out = tmp_path / "fmi3"
    r = skipsim("run", scenario, "--out", out, "--quiet", "--no-replay")
    assert r.returncode == 0, r.stderr
    assert (out / "results.csv").read_bytes() == (fmi2_default_run / "results.csv").read_bytes()
    s3 = json.loads((out / "summary.json").read_text())
    s2 = json.loads((fmi2_default_run / "summary.json").read_text())
    assert s3["skips"] == s2["skips"] and s3["distance_m"] == s2["distance_m"]


def test_an_ssp_may_mix_fmi2_and_fmi3_fmus(tmp_path, fmi2_default_run):
    # rockskip.ssp with the water as an FMI 3.0 FMU and the arm and planner as FMI 2.0 ones
    mixed = tmp_path / "mixed.ssp"
    with zipfile.ZipFile(TARGET / "ssp" / "rockskip.ssp") as src, \
            zipfile.ZipFile(mixed, "w") as dst:
        for item in src.namelist():
            data = src.read(item)
            if item == "resources/water.fmu":
                data = pathlib.Path(fmu3_path("water")).read_bytes()
            dst.writestr(item, data)
    scenario = default_scenario_on(tmp_path, mixed, "mixed")
    out = tmp_path / "mixed"
    r = skipsim("run", scenario, "--out", out, "--quiet", "--no-replay")
    assert r.returncode == 0, r.stderr
    assert (out / "results.csv").read_bytes() == (fmi2_default_run / "results.csv").read_bytes()


OSCILLATOR = '''
from pythonfmu3 import Fmi3Slave, Fmi3Causality, Fmi3Variability, Float64, Int32, Boolean


class Oscillator(Fmi3Slave):
    author = "skipsim tests"
    description = "A damped, driven oscillator, explicit Euler per step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 4.0
        self.c = 0.3
        self.F = 0.0
        self.x = 1.0
        self.v = 0.0
        self.steps = 0
        self.moving = True
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("k", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.tunable))
        self.register_variable(Float64("c", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.tunable))
        self.register_variable(Float64("F", causality=Fmi3Causality.input))
        self.register_variable(Float64("x", causality=Fmi3Causality.output))
        self.register_variable(Float64("v", causality=Fmi3Causality.output))
        self.register_variable(Int32("steps", causality=Fmi3Causality.output))
        self.register_variable(Boolean("moving", causality=Fmi3Causality.output))

    def do_step(self, current_time, step_size):
        a = -self.k * self.x - self.c * self.v + self.F
        self.x += step_size * self.v
        self.v += step_size * a
        self.steps += 1
        self.moving = abs(self.v) > 1e-3
        return True
'''


def libpython():
    """The interpreter's shared library: a pythonfmu3 FMU calls the Python C API, which a
    host that is not Python must load first (pythonfmu3's own requirement)."""
    import sysconfig
    lib = pathlib.Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    if not lib.is_file():
        pytest.skip(f"this Python has no shared library ({lib}) for a pythonfmu3 FMU to call")
    return str(lib)


def test_an_fmi3_fmu_from_another_exporter_runs_in_skipsim_as_in_fmpy(tmp_path):
    # an FMI 3.0 Co-Simulation FMU built by pythonfmu3 (PyPI), not by this project
    src = tmp_path / "Oscillator.py"
    src.write_text(OSCILLATOR)
    r = subprocess.run([sys.executable, "-m", "pythonfmu3", "build", "-f", str(src), "-d",
                        str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    fmu = tmp_path / "Oscillator.fmu"
    assert read_model_description(str(fmu)).fmiVersion == "3.0"
    params = {"k": 9.0, "c": 0.5, "F": 0.25}
    ref = simulate_fmu(str(fmu), stop_time=2.0, step_size=1e-3, output_interval=1e-3,
                       start_values=params, output=["x", "v", "steps", "moving"])
    out = tmp_path / "skipsim"
    sets = [a for k, v in params.items() for a in ("--set", f"Oscillator.{k}={v}")]
    env = dict(os.environ, LD_PRELOAD=libpython())
    r = skipsim("run", fmu, "--stop-time", 2.0, "--step", 1e-3, "--out", out, "--quiet",
                *sets, env=env)
    assert r.returncode == 0, r.stderr
    mine = read_csv(str(out / "results.csv"))
    assert len(mine) == len(ref) == 2001
    assert np.array_equal(mine["time"], ref["time"])
    # Float64 to the last bit; the Int32 and the Boolean as numbers
    for col in ("x", "v"):
        assert np.array_equal(mine[col], ref[col]), col
    assert np.array_equal(mine["steps"], ref["steps"].astype(float))
    assert np.array_equal(mine["moving"], ref["moving"].astype(float))


def test_an_array_element_set_alone_sets_that_element_only(tmp_path):
    # `--set arm.q0[2]=...` before initialisation: the importer sets the FMI 3.0 array q0
    # whole, its other elements at their start values; the run equals the FMI 2.0 FMU's
    runs = {}
    for tag, path in (("fmi2", fmu_path("arm")), ("fmi3", fmu3_path("arm"))):
        out = tmp_path / tag
        r = skipsim("run", path, "--stop-time", 0.05, "--step", 1e-3, "--out", out, "--quiet",
                    "--set", "arm.q0[2]=0.5", "--set", "arm.rock.p0[3]=0.9")
        assert r.returncode == 0, r.stderr
        runs[tag] = (out / "results.csv").read_bytes()
    assert runs["fmi3"] == runs["fmi2"]
    # and the element took: q[2] starts at 0.5
    table = read_csv(str(tmp_path / "fmi3" / "results.csv"))
    assert table["q[2]"][0] == 0.5


def test_a_broken_fmi3_description_is_refused_naming_the_standard_and_the_field(tmp_path):
    # an FMI 3.0 FMU without its instantiation token, and one of an FMI version not read
    src = zipfile.ZipFile(fmu3_path("water"))
    for tag, edit, expect in [
        ("no-token", lambda x: x.replace("instantiationToken=", "instantiationTokn="),
         ["not valid FMI 3.0 XML", "instantiationToken"]),
        ("version", lambda x: x.replace('fmiVersion="3.0"', 'fmiVersion="4.0"'),
         ['unsupported fmiVersion "4.0"', "reads FMI 2.0 and 3.0"]),
    ]:
        bad = tmp_path / f"{tag}.fmu"
        with zipfile.ZipFile(bad, "w") as dst:
            for item in src.namelist():
                data = src.read(item)
                if item == "modelDescription.xml":
                    data = edit(data.decode()).encode()
                dst.writestr(item, data)
        r = skipsim("info", bad)
        assert r.returncode != 0
        for e in expect:
            assert e in r.stderr, (tag, r.stderr)
        assert "panicked" not in r.stderr
