"""The call-sequence fuzzer (tests/fuzz_fmi.py) on every FMU of the project, each in a child
process: no crash, no hang, no call the FMI 2.0 state table forbids answered with OK. The
time budget per FMU is SKIPSIM_FUZZ_SECONDS (default 8 s: about a minute in all, within CI's
budget); the seed SKIPSIM_FUZZ_SEED (default 1) makes a run reproducible."""
import json
import os
import subprocess
import sys
import tempfile

import pytest

from conftest import PRODUCT_FMUS, TEST_FMUS, fmu_path

FUZZER = os.path.join(os.path.dirname(__file__), "fuzz_fmi.py")
SECONDS = float(os.environ.get("SKIPSIM_FUZZ_SECONDS", "8"))
SEED = int(os.environ.get("SKIPSIM_FUZZ_SEED", "1"))


@pytest.mark.parametrize("name", PRODUCT_FMUS + TEST_FMUS)
def test_random_call_sequences_never_crash_hang_or_get_a_forbidden_ok(name):
    with tempfile.NamedTemporaryFile("r", suffix=".seed") as progress:
        cmd = [sys.executable, FUZZER, fmu_path(name), "--seconds", str(SECONDS),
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
    print(f"{name}: {stats['sequences']} sequences, {stats['calls']} calls, "
          f"{stats['forbidden_ok']} forbidden OKs, {stats['log_messages']} log messages")
    assert stats["forbidden_ok"] == 0, stats["examples"]
    assert stats["ok"].get("fmi2DoStep", 0) > 0, "the sequences reach stepping"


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
