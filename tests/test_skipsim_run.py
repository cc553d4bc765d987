"""`skipsim run` against fmpy's simulate_fmu on the same FMU and step (issue 5): the recorded
outputs agree to 1e-12, and the CSV has the header fmpy users know (time, then names)."""
import json
import subprocess

import numpy as np
from fmpy import simulate_fmu, read_csv

from conftest import ROOT, TARGET, fmu_path

SKIPSIM = TARGET / "release" / "skipsim"


def skipsim(*args):
    r = subprocess.run([str(SKIPSIM), *map(str, args)], capture_output=True, text=True)
    return r


def test_skipsim_run_equals_fmpy_simulate_fmu(tmp_path):
    for name, params, outputs in [
        ("dahlquist", {"k": 2.0, "x0": 3.0, "u": 0.5}, ["x"]),
        ("mass", {"m": 2.0, "k": 8.0, "d": 0.3, "x0": 0.2, "f_in": 1.5}, ["x", "v"]),
    ]:
        path = fmu_path(name)
        ref = simulate_fmu(path, start_time=0.0, stop_time=2.0, step_size=1e-3,
                           output_interval=1e-3, start_values=params, output=outputs)
        out = tmp_path / name
        sets = [a for k, v in params.items() for a in ("--set", f"{name}.{k}={v}")]
        r = skipsim("run", path, "--stop-time", 2.0, "--step", 1e-3, "--out", out, "--quiet", *sets)
        assert r.returncode == 0, r.stderr
        mine = read_csv(str(out / "results.csv"))
        assert mine.dtype.names[0] == "time"
        assert len(mine) == len(ref), (len(mine), len(ref))
        assert np.max(np.abs(mine["time"] - ref["time"])) < 1e-12
        worst = 0.0
        for o in outputs:
            worst = max(worst, float(np.max(np.abs(mine[o] - ref[o]))))
        print(f"{name}: skipsim run vs fmpy simulate_fmu over {len(ref)} samples: largest difference {worst:.1e}")
        assert worst <= 1e-12
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] == "ok" and summary["steps"] == 2000


def test_skipsim_run_refuses_an_unknown_variable_and_says_so(tmp_path):
    r = skipsim("run", fmu_path("dahlquist"), "--stop-time", 1, "--set", "dahlquist.nope=1",
                "--out", tmp_path)
    assert r.returncode != 0
    assert "has no variable `nope`" in r.stderr


def test_skipsim_run_json_summary(tmp_path):
    r = skipsim("run", fmu_path("dahlquist"), "--stop-time", 1, "--step", 0.1, "--out", tmp_path,
                "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["steps"] == 10 and s["status"] == "ok"
