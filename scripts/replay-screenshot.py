#!/usr/bin/env python3
"""A picture of a run's 3-D replay: opens DIR/replay.html in headless Chromium (Playwright from
.venv, Debian's chromium: scripts/setup.sh installs both), goes to an event through the page's
own buttons (`release`, `contact 1`, ...) or to a time, and saves a PNG.

    .venv/bin/python scripts/replay-screenshot.py results/default docs/results/replay-default.png \\
        --event "contact 1" --after 0.12 [--follow] [--size 1280x720]
"""
import argparse
import pathlib

from playwright.sync_api import sync_playwright

ARGS = ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=pathlib.Path)
    ap.add_argument("png", type=pathlib.Path)
    ap.add_argument("--event", help="an event button's name (release, contact 1, sunk, ...)")
    ap.add_argument("--time", type=float, help="a time (s) instead of an event")
    ap.add_argument("--after", type=float, default=0.0, help="seconds after the event")
    ap.add_argument("--follow", action="store_true", help="the camera that follows the stone")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    a = ap.parse_args()
    w, h = map(int, a.size.split("x"))
    errors = []
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=a.chromium, args=ARGS)
        page = b.new_page(viewport={"width": w, "height": h})
        page.on("console", lambda m: m.type == "error" and errors.append(m.text))
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto((a.dir / "replay.html").resolve().as_uri())
        page.wait_for_function("window.skipsim && window.skipsim.ready", timeout=60_000)
        if a.event:
            page.click(f"button[data-event='{a.event}']")
        t = a.time if a.time is not None else page.evaluate("window.skipsim.time()")
        t += a.after
        page.evaluate(f"(() => {{ const s = document.getElementById('time'); s.value = {t};"
                      " s.dispatchEvent(new Event('input')); })()")
        if a.follow:
            page.keyboard.press("f")
        page.evaluate("window.skipsim.drawn()")
        a.png.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(a.png))
        b.close()
    if errors:
        raise SystemExit(f"the page reported errors: {errors}")
    print(f"{a.png}: t = {t:.3f} s")


if __name__ == "__main__":
    main()
