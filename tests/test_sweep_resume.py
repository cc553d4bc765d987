"""A sweep killed midway (SIGKILL) loses only the throws in flight: rerun into the same folder
it resumes from its journal, and the final table equals an uninterrupted run's (every cell
but the wall time, bit for bit: the throws branch from one saved state, so they are
deterministic). A resumed sweep whose design changed is refused, naming it."""
import csv
import os
import signal
import subprocess
import time

from test_hostile_host import SKIPSIM

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SWEEP = """
description = "resume test: 36 throws of the default throw's design space"
scenario = "{scenario}"
design = "grid"
throw_time = 2.0

[branch]
when = "planner.loaded"
hold = {{ "planner.hold_at_load_up" = true }}
go = {{ "planner.hold_at_load_up" = false }}

[factors]
"planner.release.speed" = {{ min = 3.0, max = 4.0, levels = {speeds} }}
"planner.release.attack" = {{ min = 0.17, max = 0.35, levels = 3 }}
"planner.release.height" = {{ min = 0.3, max = 0.5, levels = 3 }}
"""


def write_sweep(path, speeds=4):
    path.write_text(SWEEP.format(scenario=os.path.join(ROOT, "scenarios", "default.toml"), speeds=speeds))
    return path


def table(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    wall = header.index("wall_s")
    return [header] + [[c for i, c in enumerate(r) if i != wall] for r in rows[1:]]


def sweep(spec, out, *extra):
    return [str(SKIPSIM), "sweep", str(spec), "--out", str(out), "--jobs", "1", "--quiet", *extra]


def interrupt(spec, out, lines, sig=signal.SIGKILL, text=False):
    """Starts the sweep into `out` and sends it `sig` once its journal has more than `lines`
    lines (the header and a throw each; at most 300 s): the process and the journal."""
    p = subprocess.Popen(sweep(spec, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=text)
    journal = out / "sweep.journal.csv"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not (journal.is_file() and len(journal.read_text().splitlines()) > lines):
        time.sleep(0.05)
    p.send_signal(sig)
    return p, journal


def test_a_killed_sweep_resumes_and_ends_with_the_uninterrupted_table(tmp_path):
    spec = write_sweep(tmp_path / "sweep.toml")
    whole = tmp_path / "whole"
    r = subprocess.run(sweep(spec, whole), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    # the same sweep, killed once some throws are in the journal
    out = tmp_path / "killed"
    p, journal = interrupt(spec, out, 6)
    p.wait()
    kept = len(journal.read_text().splitlines()) - 1
    assert 5 <= kept < 36, f"{kept} throws in the journal at the kill"
    assert not (out / "sweep.csv").exists()
    # rerun into the same folder: resumed
    r = subprocess.run(sweep(spec, out)[:-1], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "resuming the unfinished run" in r.stderr and f"{kept} throws done" in r.stderr, r.stderr
    assert table(out / "sweep.csv") == table(whole / "sweep.csv")
    assert not journal.exists(), "the journal is removed once sweep.csv is written"


def test_a_resumed_sweep_with_another_design_is_refused(tmp_path):
    spec = write_sweep(tmp_path / "sweep.toml")
    out = tmp_path / "out"
    p, _ = interrupt(spec, out, 2)
    p.wait()
    write_sweep(spec, speeds=5)
    r = subprocess.run(sweep(spec, out), capture_output=True, text=True, timeout=600)
    assert r.returncode != 0
    assert "was started with a different design (its factors, levels or samples)" in r.stderr, r.stderr
    # --fresh starts over
    r = subprocess.run(sweep(spec, out, "--fresh"), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr


def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path):
    spec = write_sweep(tmp_path / "sweep.toml")
    out = tmp_path / "out"
    p, journal = interrupt(spec, out, 3, signal.SIGINT, text=True)
    _, err = p.communicate(timeout=120)
    assert p.returncode != 0
    assert "interrupted" in err and "run the same command again to resume" in err, err
    kept = len(journal.read_text().splitlines()) - 1
    assert kept >= 3
    r = subprocess.run(sweep(spec, out)[:-1], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and f"{kept} throws done" in r.stderr, r.stderr


def test_progress_as_json_lines_for_a_schedulers_log(tmp_path):
    import json

    spec = write_sweep(tmp_path / "sweep.toml", speeds=2)
    cmd = [c for c in sweep(spec, tmp_path / "out") if c != "--quiet"] + ["--progress-json"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    lines = [json.loads(l) for l in r.stderr.splitlines() if l.startswith("{")]
    assert lines, r.stderr
    last = lines[-1]
    assert last["done"] == last["total"] == 18 and last["failed"] == 0 and last["eta_s"] == 0
    assert all(l["throws_per_s"] > 0 for l in lines)


def test_a_resumed_sweep_with_a_changed_fmu_is_refused_naming_it(tmp_path):
    import shutil
    import zipfile

    # the default system from its SSD with copies of the FMUs, so one can be changed
    sysdir = tmp_path / "system"
    (sysdir / "resources").mkdir(parents=True)
    shutil.copy(os.path.join(ROOT, "systems", "rockskip", "SystemStructure.ssd"), sysdir)
    for name in ("arm", "water", "planner"):
        shutil.copy(os.path.join(ROOT, "target", "fmu", f"{name}.fmu"), sysdir / "resources")
    scenario = tmp_path / "scenario.toml"
    text = open(os.path.join(ROOT, "scenarios", "default.toml")).read()
    scenario.write_text(text.replace('system = "../target/ssp/rockskip.ssp"',
                                     f'system = "{sysdir / "SystemStructure.ssd"}"'))
    spec = tmp_path / "sweep.toml"
    spec.write_text(SWEEP.format(scenario=scenario, speeds=4))
    out = tmp_path / "out"
    p, _ = interrupt(spec, out, 2)
    p.wait()
    # the water FMU rebuilt (here: the same FMU with one more file in it)
    with zipfile.ZipFile(sysdir / "resources" / "water.fmu", "a") as z:
        z.writestr("documentation/note.txt", "rebuilt")
    r = subprocess.run(sweep(spec, out), capture_output=True, text=True, timeout=600)
    assert r.returncode != 0
    assert "FMU for component `water`" in r.stderr, r.stderr
