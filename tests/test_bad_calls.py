"""Bad calls are refused with a logged reason, never crash the host, and lose nothing: the
instance keeps working afterwards. The logger here is a plain ctypes callback (it cannot see
variadic arguments), so the messages also show that such hosts get readable text."""
import ctypes
import math
import os
import shutil

import pytest


def test_do_step_before_initialisation(captured):
    c = captured("water").instantiate()
    with pytest.raises(Exception):
        c.fmu.doStep(0.0, 1e-3)
    assert any("fmi2DoStep: not allowed in state instantiated" in m for m in c.errors()), c.messages
    assert all(cat == "logStatusError" for s, cat, m in c.messages if s == 3)
    c.init()
    c.fmu.doStep(0.0, 1e-3)


def test_unknown_value_reference_and_wrong_type(captured):
    c = captured("water").instantiate().init()
    with pytest.raises(Exception):
        c.fmu.getReal([9999])
    assert any("unknown value reference 9999" in m for m in c.errors())
    with pytest.raises(Exception):
        c.fmu.getBoolean([c.vr["rock.f[3]"]])
    assert any("is a Real, not a Boolean" in m for m in c.errors())
    c.fmu.doStep(0.0, 1e-3)


def test_nan_input_is_refused_and_the_old_value_kept(captured):
    c = captured("water").instantiate().init()
    pz, fz = c.vr["rock.p[3]"], c.vr["rock.f[3]"]
    c.fmu.setReal([pz], [0.0])
    c.fmu.setReal([c.vr["rock.v[1]"], c.vr["rock.v[3]"]], [3.0, -1.0])
    before = c.fmu.getReal([fz])[0]
    assert before > 0
    for bad in (math.nan, math.inf):
        with pytest.raises(Exception):
            c.fmu.setReal([pz], [bad])
    assert any("rock.p[3]" in m and "not a finite number" in m for m in c.errors())
    assert c.fmu.getReal([fz])[0] == before
    assert c.fmu.getReal([pz])[0] == 0.0
    c.fmu.doStep(0.0, 1e-3)


def test_out_of_range_parameter(captured):
    c = captured("water").instantiate()
    rho = c.vr["rho"]
    with pytest.raises(Exception):
        c.fmu.setReal([rho], [5.0])
    assert any("`rho` = 5" in m and "outside its range [500, 2000]" in m for m in c.errors()), c.messages
    with pytest.raises(Exception):
        c.fmu.setInteger([c.vr["model"]], [7])
    assert any("not an item of WaterModel" in m for m in c.errors())
    c.init()
    assert c.fmu.getReal([rho]) == [1000.0]
    # a fixed-in-time variable cannot be changed after initialisation; an input can
    with pytest.raises(Exception):
        c.fmu.setReal([c.vr["rock.f[1]"]], [1.0])
    assert any("cannot be set" in m for m in c.errors())


def test_thicker_than_wide_rock_is_refused_at_initialisation(captured):
    c = captured("water").instantiate()
    c.fmu.setReal([c.vr["rock.radius"], c.vr["rock.thickness"]], [0.01, 0.05])
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    with pytest.raises(Exception):
        c.fmu.exitInitializationMode()
    assert any("not a disc" in m for m in c.errors())
    # corrected, initialisation goes through
    c.fmu.setReal([c.vr["rock.thickness"]], [0.005])
    c.fmu.exitInitializationMode()
    c.fmu.doStep(0.0, 1e-3)


def test_wrong_guid_at_instantiate(captured):
    c = captured("water", guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception):
        c.instantiate()
    assert any("GUID mismatch" in m for m in c.errors()), c.messages


def test_missing_resource_folder(captured):
    table = captured("table")
    shutil.rmtree(os.path.join(table.dir, "resources"))
    with pytest.raises(Exception):
        table.instantiate()
    assert any("resource folder" in m and "does not exist" in m for m in table.errors()), table.messages
    # an FMU that needs no resources does not care
    water = captured("water")
    shutil.rmtree(os.path.join(water.dir, "resources"), ignore_errors=True)
    water.instantiate().init()


def test_free_instance_of_null_is_harmless(captured):
    c = captured("water").instantiate().init()
    f = c.fmu.dll.fmi2FreeInstance
    f.argtypes = [ctypes.c_void_p]
    f.restype = None
    f(None)
    c.fmu.doStep(0.0, 1e-3)


def test_null_component_is_refused(captured):
    c = captured("water").instantiate()
    f = c.fmu.dll.fmi2DoStep
    f.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    f.restype = ctypes.c_int
    assert f(None, 0.0, 1e-3, 1) == 3  # fmi2Error


def test_unknown_log_category(captured):
    c = captured("water").instantiate()
    with pytest.raises(Exception):
        c.fmu.setDebugLogging(True, ["logNoSuchThing"])
    assert any("unknown log category" in m for m in c.errors())
    c.fmu.setDebugLogging(True, ["logEvents"])
