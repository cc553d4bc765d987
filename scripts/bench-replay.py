#!/usr/bin/env python3
"""What the 3-D replay costs (not part of the tests): the default scenario run N times with and
without it, alternating (this machine's speed drifts by a third between runs, so the two are
interleaved and their minimums and medians compared), the time `skipsim replay` takes to
build the page, its size, and how long headless Chromium takes to open it (Playwright from
.venv, Debian's chromium).

    .venv/bin/python scripts/bench-replay.py [--runs 8] [--scenario scenarios/default.toml]
"""
import argparse
import json
import pathlib
import statistics
import subprocess
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
SKIPSIM = ROOT / "target" / "release" / "skipsim"


def run(scenario, out, *extra):
    start = time.perf_counter()
    subprocess.run([str(SKIPSIM), "run", str(scenario), "--out", str(out), "--quiet", *extra], check=True)
    total = time.perf_counter() - start
    return json.loads((out / "summary.json").read_text())["wall_s"], total


def open_in_chromium(page, times=3):
    from playwright.sync_api import sync_playwright
    args = ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]
    seconds = []
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path="/usr/bin/chromium", args=args)
        for _ in range(times):
            tab = b.new_page(viewport={"width": 1280, "height": 720})
            start = time.perf_counter()
            tab.goto(page.as_uri())
            tab.wait_for_function("window.skipsim && window.skipsim.ready", timeout=60_000)
            seconds.append(time.perf_counter() - start)
            tab.close()
        b.close()
    return seconds


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "default.toml"))
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        res = {"on": [], "off": []}
        for _ in range(a.runs):
            res["on"].append(run(a.scenario, tmp / "on"))
            res["off"].append(run(a.scenario, tmp / "off", "--no-replay"))
        for k in ("on", "off"):
            walls = [w for w, _ in res[k]]
            totals = [t for _, t in res[k]]
            print(f"replay {k:>3}: stepping {min(walls):.3f} s min, {statistics.median(walls):.3f} s median; "
                  f"whole command {min(totals):.3f} s min, {statistics.median(totals):.3f} s median")
        for i, name in ((0, "stepping"), (1, "whole command")):
            on = min(r[i] for r in res["on"])
            off = min(r[i] for r in res["off"])
            print(f"{name}: the replay adds {100 * (on / off - 1):+.1f} % (minimums)")
        page = tmp / "on" / "replay.html"
        builds = []
        for _ in range(3):
            start = time.perf_counter()
            subprocess.run([str(SKIPSIM), "replay", str(tmp / "on")], check=True, capture_output=True)
            builds.append(time.perf_counter() - start)
        print(f"skipsim replay (build the page): {min(builds):.3f} s; replay.html {page.stat().st_size / 1e6:.2f} MB, "
              f"replay.csv {(tmp / 'on' / 'replay.csv').stat().st_size / 1e6:.2f} MB")
        try:
            opened = open_in_chromium(page)
            print(f"headless Chromium opens it in {min(opened):.2f}-{max(opened):.2f} s "
                  f"(navigation to the first frame drawn, software WebGL)")
        except Exception as e:  # no playwright or chromium here
            print(f"browser timing skipped: {e}")


if __name__ == "__main__":
    main()
