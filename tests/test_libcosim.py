"""libcosim (through libcosimpy) loads and steps every FMU built here."""
import math

import pytest
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from conftest import PRODUCT_FMUS, TEST_FMUS, fmu_path

MS = 1_000_000  # libcosim time is in nanoseconds


def run(name, initial=(), until_ms=100):
    execution = CosimExecution.from_step_size(step_size=MS)
    slave = CosimLocalSlave(fmu_path=fmu_path(name), instance_name=name)
    index = execution.add_local_slave(local_slave=slave)
    assert index >= 0, f"libcosim could not load {name}"
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for var, value in initial:
        assert execution.real_initial_value(index, refs[var], value)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    assert execution.simulate_until(target_time=until_ms * MS), f"{name} failed to step"
    return observer, index, refs


@pytest.mark.parametrize("name", PRODUCT_FMUS + TEST_FMUS)
def test_libcosim_steps(name):
    run(name)


def test_libcosim_dahlquist_matches_closed_form():
    observer, i, refs = run("dahlquist", initial=[("k", 2.0)], until_ms=500)
    x = observer.last_real_values(slave_index=i, variable_references=[refs["x"]])[0]
    assert abs(x - math.exp(-1.0)) < 1e-12


def test_libcosim_water_pushes_a_wet_rock_up():
    observer, i, refs = run("water", initial=[("rock.p[3]", 0.0), ("rock.v[3]", -1.0)], until_ms=10)
    fz = observer.last_real_values(slave_index=i, variable_references=[refs["rock.f[3]"]])[0]
    assert fz > 0
