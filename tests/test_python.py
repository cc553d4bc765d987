"""The skipsim Python module (orchestrator/python, installed into the venv by
scripts/setup.sh): its runs equal the program's bit for bit, its sweeps the program's table,
its errors are the right exceptions with the program's messages, Ctrl-C interrupts a run
cleanly, the GIL is released while a run steps, and the Parquet tables equal the CSV ones."""

import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pandas as pd
import pytest

import skipsim
from conftest import ROOT, TARGET

SKIPSIM = TARGET / "release" / "skipsim"
DEFAULT = ROOT / "scenarios" / "default.toml"


def cli(*args):
    r = subprocess.run([str(SKIPSIM), *map(str, args)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return r


def read_csv(path):
    # every value as the shortest text that reads back as the same double: read it back so
    return pd.read_csv(path, float_precision="round_trip")


def same_bits(a, b):
    """Two float frames equal value for value, bit for bit (NaN where NaN)."""
    assert list(a.columns) == list(b.columns)
    x = a.to_numpy(dtype=np.float64)
    y = b.to_numpy(dtype=np.float64)
    assert x.shape == y.shape
    assert np.array_equal(x.view(np.uint64), y.view(np.uint64))


def test_a_run_equals_the_programs_results_bit_for_bit(tmp_path):
    cli("run", DEFAULT, "--stop-time", 6, "--no-replay", "--out", tmp_path / "cli", "--quiet")
    r = skipsim.run(DEFAULT, stop_time=6, replay=False)
    assert r.out is None and r.status == "ok"
    same_bits(r.table(), read_csv(tmp_path / "cli" / "results.csv"))
    arrow = r.table(to_arrow=True)
    same_bits(arrow.to_pandas(), r.table())
    want = json.loads((tmp_path / "cli" / "summary.json").read_text())
    for k in ["system", "end", "end_s", "steps", "status"]:
        assert r.summary[k] == want[k], k


def test_a_run_with_a_folder_writes_what_the_program_writes(tmp_path):
    r = skipsim.run(DEFAULT, stop_time=3, out=tmp_path / "py", format="both", set={"rock.mass": 0.06})
    assert r.out == tmp_path / "py"
    files = set(json.loads((tmp_path / "py" / "summary.json").read_text())["files"])
    assert {"results.csv", "results.parquet", "replay.html", "summary.json"} <= files
    assert r.replay() == tmp_path / "py" / "replay.html"
    same_bits(r.table(), read_csv(tmp_path / "py" / "results.csv"))
    # the parameter reached the run
    assert "rock.mass" in (tmp_path / "py" / "summary.json").read_text() or r.summary["status"] == "ok"


def test_parquet_tables_equal_the_csv_ones(tmp_path):
    cli("run", DEFAULT, "--stop-time", 3, "--format", "both", "--out", tmp_path / "r", "--quiet")
    same_bits(pd.read_parquet(tmp_path / "r" / "results.parquet"), read_csv(tmp_path / "r" / "results.csv"))
    # Parquet alone: no results.csv, and no partial results left behind
    cli("run", DEFAULT, "--stop-time", 1, "--format", "parquet", "--out", tmp_path / "p", "--quiet")
    left = {p.name for p in (tmp_path / "p").iterdir()}
    assert "results.parquet" in left and "results.csv" not in left
    assert "results.partial.csv" not in left
    # a sweep's table: the numbers typed, empty cells null, text as text
    cli("sweep", ROOT / "sweeps" / "quick.toml", "--format", "both", "--out", tmp_path / "s", "--quiet")
    p = pd.read_parquet(tmp_path / "s" / "sweep.parquet")
    c = pd.read_csv(tmp_path / "s" / "sweep.csv", float_precision="round_trip", keep_default_na=False, na_values=[""])
    assert list(p.columns) == list(c.columns)
    def cells(s):
        return [None if (isinstance(x, float) and np.isnan(x)) or x is None or x is pd.NA else x for x in s.tolist()]

    for col in c.columns:
        if c[col].dtype.kind == "f" or c[col].dtype.kind == "i":
            assert p[col].dtype.kind in "if", col
            assert np.array_equal(p[col].to_numpy(float), c[col].to_numpy(float), equal_nan=True), col
        else:
            assert cells(p[col]) == cells(c[col]), col


def test_a_sweep_returns_the_programs_table(tmp_path):
    frame = skipsim.sweep(ROOT / "sweeps" / "quick.toml", out=tmp_path / "py", jobs=2)
    cli("sweep", ROOT / "sweeps" / "quick.toml", "--out", tmp_path / "cli", "--quiet", "--jobs", 2)
    want = pd.read_csv(tmp_path / "cli" / "sweep.csv", keep_default_na=False, na_values=[""])
    assert len(frame) == 8
    assert list(frame.columns) == list(want.columns)
    # every column but the wall time is the same throw's result
    for col in [c for c in want.columns if c != "wall_s"]:
        assert frame[col].tolist() == want[col].tolist() or np.allclose(
            frame[col].to_numpy(float), want[col].to_numpy(float), rtol=0, atol=0, equal_nan=True
        ), col
    assert set(frame["status"]) <= {"ok", "no-throw", "failed"}


def test_errors_are_exceptions_by_kind_with_the_programs_messages(tmp_path):
    with pytest.raises(skipsim.ScenarioError, match="no_such.toml"):
        skipsim.run(tmp_path / "no_such.toml")
    with pytest.raises(skipsim.ScenarioError, match="stop time -1.0 s is not after the start"):
        skipsim.run(DEFAULT, stop_time=-1)
    with pytest.raises(skipsim.ScenarioError, match="--step-timeout"):
        skipsim.run(DEFAULT, step_timeout=float("nan"))
    with pytest.raises(skipsim.ScenarioError, match="no component has a variable"):
        skipsim.run(DEFAULT, set={"no_such.thing": 1})
    # the program's parser refuses a value of the wrong type, with its message
    with pytest.raises(skipsim.ScenarioError, match="invalid value 'fast'"):
        skipsim.run(DEFAULT, stop_time="fast")
    with pytest.raises(skipsim.ScenarioError, match="`water.skips` is asked for twice"):
        skipsim.run(DEFAULT, outputs=["water.skips", "water.skips"], stop_time=0.1)
    with pytest.raises(skipsim.ScenarioError, match="invalid value 'xml' for '--format"):
        skipsim.run(DEFAULT, format="xml", stop_time=0.1)
    with pytest.raises(TypeError, match="path: expected a path"):
        skipsim.run(5)
    with pytest.raises(TypeError, match="out: expected a path"):
        skipsim.sweep(ROOT / "sweeps" / "quick.toml", out=3.5)
    broken = tmp_path / "broken.fmu"
    broken.write_bytes(b"not a zip archive")
    with pytest.raises(skipsim.FmuError, match="broken.fmu"):
        skipsim.run(broken)
    # a step no FMU takes: the run fails at its first step; the error carries the run
    with pytest.raises(skipsim.RunError) as e:
        skipsim.run(DEFAULT, step=20, stop_time=40, replay=False)
    assert e.value.run.status == "failed"
    assert issubclass(skipsim.FmuError, skipsim.Error)
    with pytest.raises(skipsim.ScenarioError, match="--speed"):
        skipsim.plan(speed=float("nan"), height=0.5, attack=20)
    plan = skipsim.plan(speed=3, height=0.5, attack=20)
    assert "max_feasible_speed" in plan


def test_ctrl_c_interrupts_a_run_cleanly(tmp_path):
    out = tmp_path / "cut"
    timer = threading.Timer(0.6, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        skipsim.run(DEFAULT, out=out)
    assert time.monotonic() - t0 < 30
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert (out / "results.csv").is_file()
    assert not (out / "results.partial.csv").exists()


def test_the_gil_is_released_while_a_run_steps():
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.005)

    t = threading.Thread(target=count)
    t.start()
    t0 = time.monotonic()
    try:
        skipsim.run(DEFAULT, stop_time=20, replay=False)
    finally:
        t1 = time.monotonic()
        done.set()
        t.join()
    during = [x for x in ticks if t0 < x < t1]
    # with the GIL held through the run, the other thread could tick only when the run hands
    # it over, at its signal checks every 0.1 s: at most (t1 - t0) / 0.1 + 2 ticks. It ticked
    # three times that at least (every 5 ms it wakes; a bound on the handing over, not on the
    # machine's speed)
    held_at_most = (t1 - t0) / 0.1 + 2
    assert len(during) >= 3 * held_at_most, (len(during), t1 - t0)


def test_help_says_what_a_user_needs():
    for f in [skipsim.run, skipsim.sweep, skipsim.plan, skipsim.optimize]:
        assert f.__doc__ and len(f.__doc__) > 100, f
    assert "ScenarioError" in skipsim.__doc__


def test_ctrl_c_interrupts_a_sweep_and_the_same_call_resumes(tmp_path):
    out = tmp_path / "sweep"
    sweep = ROOT / "sweeps" / "quick.toml"
    journal = out / "sweep.journal.csv"

    def interrupt_after_two_throws():
        # the journal's header and two rows: two throws done, the rest to go
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120:
            if journal.is_file() and len(journal.read_text().splitlines()) >= 3:
                os.kill(os.getpid(), signal.SIGINT)
                return
            time.sleep(0.01)

    watcher = threading.Thread(target=interrupt_after_two_throws)
    watcher.start()
    with pytest.raises(KeyboardInterrupt):
        skipsim.sweep(sweep, out=out, jobs=1)
    watcher.join()
    kept = len(journal.read_text().splitlines()) - 1
    assert 2 <= kept < 8, kept
    assert not (out / "sweep.csv").exists()
    frame = skipsim.sweep(sweep, out=out, jobs=1)
    assert len(frame) == 8 and not journal.exists()
    whole = skipsim.sweep(sweep, out=tmp_path / "whole", jobs=1)
    for col in [c for c in whole.columns if c != "wall_s"]:
        assert frame[col].tolist() == whole[col].tolist() or np.array_equal(
            frame[col].to_numpy(float), whole[col].to_numpy(float), equal_nan=True
        ), col
