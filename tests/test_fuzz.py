"""The call-sequence fuzzers (tests/fuzz_fmi.py, and tests/fuzz_fmi3.py for the FMI 3.0 FMUs)
on every FMU of the project, each in a child process: no crash, no hang, no call the
standard's state table forbids answered with OK. The time budget per FMU is
SKIPSIM_FUZZ_SECONDS (default 8 s for FMI 2.0, half that for the FMI 3.0 glue, which runs on
the same instance code: about 75 s in all, within CI's budget); the seed SKIPSIM_FUZZ_SEED
(default 1) makes a run reproducible."""
import json
import os
import subprocess
import sys
import tempfile

import pytest

from conftest import PRODUCT_FMUS, TEST_FMUS, fmu3_path, fmu_path

FUZZER = os.path.join(os.path.dirname(__file__), "fuzz_fmi.py")
FUZZER3 = os.path.join(os.path.dirname(__file__), "fuzz_fmi3.py")
SECONDS = float(os.environ.get("SKIPSIM_FUZZ_SECONDS", "8"))
SEED = int(os.environ.get("SKIPSIM_FUZZ_SEED", "1"))


@pytest.mark.parametrize("standard", ["2.0", "3.0"])
@pytest.mark.parametrize("name", PRODUCT_FMUS + TEST_FMUS)
def test_random_call_sequences_never_crash_hang_or_get_a_forbidden_ok(name, standard):
    fuzzer, path, seconds = (FUZZER, fmu_path(name), SECONDS) if standard == "2.0" else \
        (FUZZER3, fmu3_path(name), SECONDS / 2)
    with tempfile.NamedTemporaryFile("r", suffix=".seed") as progress:
        cmd = [sys.executable, fuzzer, path, "--seconds", str(seconds),
               "--seed", str(SEED), "--progress", progress.name]
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=SECONDS + 60)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{name}: hang in sequence seed {progress.read()} "
                        f"(reproduce: {' '.join(cmd[:2])} {cmd[2]} --seed {progress.read()})")
        last = progress.read()
    assert r.returncode == 0, (f"{name}: the fuzzer's process died ({r.returncode}) in sequence "
                               f"seed {last}: {r.stderr[-2000:]}")
    stats = json.loads(r.stdout.strip().splitlines()[-1])
    print(f"{name} (FMI {standard}): {stats['sequences']} sequences, {stats['calls']} calls, "
          f"{stats['forbidden_ok']} forbidden OKs, {stats['log_messages']} log messages")
    assert stats["forbidden_ok"] == 0, stats["examples"]
    step = "fmi2DoStep" if standard == "2.0" else "fmi3DoStep"
    assert stats["ok"].get(step, 0) > 0, "the sequences reach stepping"


def test_the_fuzzer_flags_an_fmu_that_says_ok_to_everything():
    # the state tracker against an FMU that answers fmi2OK to every call: it must count
    # forbidden OKs (fmi2DoStep before initialisation, fmi2CancelStep, ...)
    sys.path.insert(0, os.path.dirname(__file__))
    import random

    import fuzz_fmi

    class Yes:
        def __getattr__(self, name):
            return lambda *args: 1 if name == "fmi2Instantiate" else 0

    class FakeFmu:
        lib = Yes()
        guid = b"{x}"
        uri = b"file:///x"
        vars = {"Real": [0], "Integer": [1], "Boolean": [2], "String": []}
        cb = fuzz_fmi.Callbacks()

    stats = {"calls": 0, "forbidden_ok": 0, "examples": [], "seed": 0, "ok": {}}
    for seed in range(50):
        stats["seed"] = seed
        rng = random.Random(seed)
        fuzz_fmi.Sequence(FakeFmu(), rng, stats).run(40)
    assert stats["forbidden_ok"] > 50, stats


def test_the_fmi3_fuzzer_flags_an_fmu_that_says_ok_to_everything():
    # the FMI 3.0 state tracker against an FMU that answers fmi3OK to every call
    sys.path.insert(0, os.path.dirname(__file__))
    import random

    import fuzz_fmi3

    class Yes:
        def __getattr__(self, name):
            return lambda *args: 1 if name == "fmi3InstantiateCoSimulation" else 0

    class FakeFmu:
        lib = Yes()
        token = b"{x}"
        resources = b"/x/"
        vars = {"Float64": {0: 3}, "Int32": {3: 1}, "Int64": {}, "Boolean": {4: 1}, "String": {}}
        elements = [1, 2]
        log = None

    stats = {"calls": 0, "forbidden_ok": 0, "examples": [], "seed": 0, "ok": {}}
    for seed in range(50):
        stats["seed"] = seed
        fuzz_fmi3.Sequence3(FakeFmu(), random.Random(seed), stats).run(40)
    assert stats["forbidden_ok"] > 50, stats
