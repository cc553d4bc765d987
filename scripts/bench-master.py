#!/usr/bin/env python3
"""Benchmark of the master algorithm's overhead per communication step (issues 5 and 12): the
Dahlquist test FMU (a few arithmetic operations per step, so the master's cost dominates)
stepped N times with the same step and recording one output every step, by
`skipsim run`, fmpy's simulate_fmu and libcosim (libcosimpy, time-series observer); then
water.fmu with every output recorded (13 values a step: the recording's cost), by skipsim
and fmpy. Prints the time per step of each and the ratios, measured in this run.

    .venv/bin/python scripts/bench-master.py [STEPS]
"""
import json
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
FMU = ROOT / "target" / "test-fmu" / "dahlquist.fmu"
WATER = ROOT / "target" / "fmu" / "water.fmu"
SKIPSIM = ROOT / "target" / "release" / "skipsim"


def skipsim(steps, h, fmu=FMU, output=("--output", "x")):
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        r = subprocess.run([str(SKIPSIM), "run", str(fmu), "--stop-time", str(steps * h),
                            "--step", str(h), "--out", out, "--json", *output],
                           capture_output=True, text=True, check=True)
        total = time.perf_counter() - t0
        s = json.loads(r.stdout)
        assert s["steps"] == steps, s["steps"]
        # the stepping loop (with recording), and the whole process (load, CSV, exit)
        return s["wall_s"] / steps, total / steps


def fmpy(steps, h, fmu=FMU, output=("x",)):
    from fmpy import simulate_fmu
    t0 = time.perf_counter()
    # output None: every output, as skipsim records a single FMU by default
    r = simulate_fmu(str(fmu), stop_time=steps * h, step_size=h, output_interval=h,
                     output=None if output is None else list(output))
    dt = time.perf_counter() - t0
    assert len(r) == steps + 1, len(r)
    return dt / steps


def libcosim(steps, h):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    ns = int(round(h * 1e9))
    t0 = time.perf_counter()
    ex = CosimExecution.from_step_size(step_size=ns)
    i = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(FMU), instance_name="d"))
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(i)}
    obs = CosimObserver.create_time_series(buffer_size=steps + 10)
    ex.add_observer(observer=obs)
    obs.start_time_series(i, refs["x"], CosimVariableType.REAL)
    assert ex.simulate_until(target_time=steps * ns)
    dt = time.perf_counter() - t0
    return dt / steps


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 200_000
    h = 1e-4
    loop, whole = skipsim(steps, h)
    f = fmpy(steps, h)
    c = libcosim(steps, h)
    best = min(f, c)
    print(f"master overhead per communication step, Dahlquist FMU, {steps} steps of {h} s, "
          f"one output recorded every step:")
    print(f"  skipsim run    {loop * 1e6:8.3f} us per step (stepping loop; "
          f"{whole * 1e6:.3f} us with loading, CSV writing and process start)")
    print(f"  fmpy           {f * 1e6:8.3f} us per step   ({f / loop:7.1f} x skipsim)")
    print(f"  libcosimpy     {c * 1e6:8.3f} us per step   ({c / loop:7.1f} x skipsim)")
    print(f"  faster of fmpy and libcosimpy / skipsim: {best / loop:.1f} x "
          f"(target: at least 20 x); whole process: {best / whole:.1f} x")
    wsteps = steps // 2
    wloop, wwhole = skipsim(wsteps, h, WATER, ())
    wf = fmpy(wsteps, h, WATER, None)
    print(f"water.fmu, {wsteps} steps of {h} s, every output recorded every step:")
    print(f"  skipsim run    {wloop * 1e6:8.3f} us per step (stepping loop; "
          f"{wwhole * 1e6:.3f} us with loading, CSV writing and process start)")
    print(f"  fmpy           {wf * 1e6:8.3f} us per step   ({wf / wloop:7.1f} x skipsim; "
          f"whole process {wf / wwhole:.1f} x; target: at least 25 x)")


if __name__ == "__main__":
    main()
