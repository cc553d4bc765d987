"""The rock-skipping SSP (target/ssp/rockskip.ssp) in libcosim's own SSP reader: it loads the
three FMUs and their 68 connections and steps the system; the planner starts its approach and
the rock rests on the table. (fmpy's experimental `fmpy.ssp.simulate_ssp` starts every
connection at 0.0 instead of the outputs after initialisation, so the planner and the water
receive a zero quaternion at the first step and refuse it with a logged reason; see
docs/master.md.)"""
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver

from conftest import TARGET

MS = 1_000_000


def test_libcosim_runs_the_rockskip_ssp():
    ssp = TARGET / "ssp" / "rockskip.ssp"
    assert ssp.is_file(), "run scripts/build-fmus.sh"
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=MS)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer=observer)
    assert ex.simulate_until(target_time=300 * MS)
    names = {}
    for i in range(3):
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(i)}
        names[i] = refs
    arm = next(i for i, r in names.items() if "rock.grasped" in r)
    planner = next(i for i, r in names.items() if "plan.ok" in r)
    z = observer.last_real_values(slave_index=arm, variable_references=[names[arm]["rock.p[3]"]])[0]
    phase = observer.last_integer_values(slave_index=planner,
                                         variable_references=[names[planner]["phase"]])[0]
    print(f"libcosim, rockskip.ssp, 0.3 s: planner phase {phase}, rock z {z:.4f} m")
    assert phase == 0
    assert abs(z - 0.2575) < 1e-3
