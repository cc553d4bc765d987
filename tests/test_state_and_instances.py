"""FMU state save/restore and serialisation through fmpy, and several instances of one FMU in
one process (the FMUs keep no global state)."""
import math

import numpy as np
from fmpy import simulate_fmu

from conftest import fmu_path


def drive(c, t0, n, h=1e-3):
    """Steps the water FMU along a dive, returning the vertical force after each step."""
    out = []
    for i in range(n):
        t = t0 + i * h
        c.fmu.setReal([c.vr["rock.p[3]"], c.vr["rock.v[1]"], c.vr["rock.v[3]"]],
                      [0.01 - 0.5 * t, 4.0, -0.5])
        c.fmu.doStep(t, h)
        out.append(c.fmu.getReal([c.vr["rock.f[3]"]])[0])
    return out


def test_get_set_and_serialized_state_reproduce_the_run(captured):
    c = captured("water").instantiate().init()
    drive(c, 0.0, 10)
    state = c.fmu.getFMUstate()
    first = drive(c, 0.01, 20)
    c.fmu.setFMUstate(state)
    assert drive(c, 0.01, 20) == first
    blob = c.fmu.serializeFMUstate(state)
    c.fmu.freeFMUstate(state)
    other = captured("water", instance_name="other").instantiate().init()
    restored = other.fmu.deSerializeFMUstate(blob)
    other.fmu.setFMUstate(restored)
    assert drive(other, 0.01, 20) == first
    other.fmu.freeFMUstate(restored)


def test_two_instances_in_one_process_are_independent(captured):
    a = captured("dahlquist", instance_name="a").instantiate()
    b = captured("dahlquist", instance_name="b").instantiate()
    a.fmu.setReal([a.vr["k"]], [1.0])
    b.fmu.setReal([b.vr["k"]], [4.0])
    a.init()
    b.init()
    for i in range(100):
        a.fmu.doStep(i * 0.01, 0.01)
        b.fmu.doStep(i * 0.01, 0.01)
    assert abs(a.fmu.getReal([a.vr["x"]])[0] - math.exp(-1.0)) < 1e-14
    assert abs(b.fmu.getReal([b.vr["x"]])[0] - math.exp(-4.0)) < 1e-14


def test_fmpy_simulates_dahlquist_to_the_closed_form():
    r = simulate_fmu(fmu_path("dahlquist"), stop_time=2.0, step_size=0.05, output_interval=0.05,
                     start_values={"k": 1.5, "x0": 2.0})
    assert np.allclose(r["x"], 2.0 * np.exp(-1.5 * r["time"]), rtol=1e-13, atol=0)


def test_table_fmu_reads_its_resources():
    r = simulate_fmu(fmu_path("table"), stop_time=2.0, step_size=0.25, output_interval=0.25,
                     start_values={"offset": 1.0})
    assert r["rows"][0] == 5
    assert np.allclose(r["y"][:5], 1.0 + np.array([0.0, 0.5, 1.0, 1.5, 2.0]))
    assert r["y"][-1] == 0.0
