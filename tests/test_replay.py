"""The 3-D replay (issue 14) in headless Chromium: the page of a launcher run and of the
default pick and throw opens from disk without a console error, its controls seek to the
release and to the first contact with the water, and the pixels at the stone's and the arm's
projected positions have their colours at those times.

Independent numbers: the stone's position comes from the run's own track (replay.csv, read
here), projected with the page's camera matrix by this test; the arm's link poses are the
page's (a Rust test checks them against the arm FMU's grasp frame). Each colour check is
paired with one that must fail (no stone colour three stone diameters above the stone, none
of the arm's colours 0.4 m above the arm) so the checks can tell.

Screenshots: target/replay-test/*.png. Chromium: Debian's (scripts/setup.sh installs it),
or CHROMIUM=PATH."""
import colorsys
import csv
import json
import os
import pathlib
import subprocess
import time

import numpy as np
import pytest
from PIL import Image

from conftest import ROOT, TARGET

SKIPSIM = TARGET / "release" / "skipsim"
SHOTS = TARGET / "replay-test"
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
WIDTH, HEIGHT = 1280, 720

playwright = pytest.importorskip("playwright.sync_api")


def run(scenario, out, *extra):
    r = subprocess.run([str(SKIPSIM), "run", str(scenario), "--out", str(out), "--quiet", *extra],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "summary.json").read_text())


def track(out):
    with open(out / "replay.csv") as f:
        rows = list(csv.reader(f))
    names = rows[0]
    values = np.array([[float(x) for x in r] for r in rows[1:]])
    return {n: values[:, i] for i, n in enumerate(names)}


def at(tr, name, t):
    return float(np.interp(t, tr["time"], tr[name]))


def stone_at(tr, t):
    return np.array([at(tr, f"arm.rock.p[{k}]", t) for k in (1, 2, 3)])


def project(vp, p):
    """Pixel (x right, y down) of world point p under the column-major 4x4 matrix vp."""
    m = np.array(vp).reshape(4, 4).T
    c = m @ np.array([*p, 1.0])
    ndc = c[:3] / c[3]
    return np.array([(ndc[0] + 1) / 2 * WIDTH, (1 - ndc[1]) / 2 * HEIGHT]), c[3]


def hsv(rgb):
    h, s, v = colorsys.rgb_to_hsv(*(np.array(rgb) / 255.0))
    return h * 360, s, v


def like(pixel, reference):
    """A lit pixel of a surface of colour `reference` (hex): the hue within 10 degrees and the
    saturation within 0.2 of the reference's (shading changes mostly the value)."""
    ref = tuple(int(reference[i:i + 2], 16) for i in (1, 3, 5))
    h, s, v = hsv(pixel)
    hr, sr, _ = hsv(ref)
    dh = min(abs(h - hr), 360 - abs(h - hr))
    return dh < 10 and abs(s - sr) < 0.2 and v > 0.15


def arm_like(pixel, colours):
    """A pixel of the arm: its orange, or its grey and black (no other surface of the scene is
    without colour: the ground is green-grey, the sky and the table blue-grey)."""
    return like(pixel, colours["arm_orange"]) or hsv(pixel)[1] < 0.06


def count(image, centre, radius, reference):
    """How many pixels within `radius` of `centre` look like `reference` (a colour, or a
    function of a pixel), and how many were looked at."""
    im = np.asarray(image.convert("RGB"))
    x0, y0 = centre
    hits = seen = 0
    r = max(2, int(radius))
    for y in range(int(y0) - r, int(y0) + r + 1):
        for x in range(int(x0) - r, int(x0) + r + 1):
            if (x - x0) ** 2 + (y - y0) ** 2 > r * r or not (0 <= x < WIDTH and 0 <= y < HEIGHT):
                continue
            seen += 1
            hits += reference(im[y, x]) if callable(reference) else like(im[y, x], reference)
    return hits, seen


class Page:
    def __init__(self, browser, path):
        self.errors = []
        self.page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        start = time.perf_counter()
        self.page.goto(path.as_uri())
        self.page.wait_for_function("window.skipsim && window.skipsim.ready", timeout=60_000)
        self.open_s = time.perf_counter() - start
        self.colours = self.page.evaluate(
            "JSON.parse(document.getElementById('replay-data').textContent).colours")

    def key(self, k):
        self.page.keyboard.press(k)
        self.page.evaluate("window.skipsim.drawn()")

    def click(self, selector):
        self.page.click(selector)
        self.page.evaluate("window.skipsim.drawn()")

    def time(self):
        return self.page.evaluate("window.skipsim.time()")

    def phase(self):
        return self.page.inner_text("#phase")

    def shot(self, name):
        SHOTS.mkdir(parents=True, exist_ok=True)
        path = SHOTS / f"{name}.png"
        self.page.screenshot(path=str(path))
        return Image.open(path)

    def vp(self):
        return self.page.evaluate("window.skipsim.viewProjection()")


@pytest.fixture(scope="module")
def browser():
    if not pathlib.Path(CHROMIUM).is_file():
        pytest.fail(f"{CHROMIUM} is missing: scripts/setup.sh installs Debian's chromium")
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--no-first-run"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("default")
    return out, run(ROOT / "scenarios" / "default.toml", out)


@pytest.fixture(scope="module")
def default_page(browser, default_run):
    """The default run's replay, opened once for the tests that read it (it takes most of
    their time to load with software WebGL); each test sets the state it needs."""
    out, _ = default_run
    return Page(browser, out / "replay.html")


@pytest.fixture(scope="module")
def launcher_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("launcher")
    return out, run(ROOT / "scenarios" / "launcher.toml", out)


def check_stone(page, tr, t, name, radius):
    """The stone's colour covers its projected disc at time t, and not three diameters above."""
    image = page.shot(name)
    p = stone_at(tr, t)
    vp = page.vp()
    centre, w = project(vp, p)
    assert w > 0, "the stone is behind the camera"
    edge, _ = project(vp, p + np.array([0.0, 0.0, radius]))
    r_px = max(3.0, 0.8 * np.linalg.norm(edge - centre))
    hits, seen = count(image, centre, r_px, page.colours["stone"])
    beside, _ = project(vp, p + np.array([0.0, 0.0, 6 * radius]))
    miss, seen_beside = count(image, beside, r_px, page.colours["stone"])
    print(f"{name}: t = {t:.3f} s, stone at pixel {centre.round(1)} (radius {r_px:.1f} px): "
          f"{hits}/{seen} stone-coloured, {miss}/{seen_beside} three diameters above")
    assert hits >= 0.25 * seen, f"{name}: the stone is not drawn where the track puts it"
    assert miss <= 0.05 * seen_beside, f"{name}: stone colour where the stone is not"
    return image


def test_launcher_replay_seeks_to_the_release_and_the_first_contact(browser, launcher_run):
    out, summary = launcher_run
    tr = track(out)
    page = Page(browser, out / "replay.html")
    events = {e["name"]: e["t"] for e in page.page.evaluate("window.skipsim.events")}
    contacts = summary["rockskip"]["contacts"]
    assert events["release"] == pytest.approx(tr["time"][0])
    assert events["contact 1"] == pytest.approx(contacts[0]["t_s"], abs=1e-9)
    page.key("f")
    page.key("End")
    # the page holds its times to the microsecond (replay.rs writes them rounded to 6 decimals)
    assert page.time() == pytest.approx(round(tr["time"][-1], 6), abs=1e-12)
    page.key("r")
    assert page.time() == pytest.approx(events["release"])
    assert page.phase() == "flight"
    check_stone(page, tr, page.time(), "launcher-release", summary["scene"]["rock_radius_m"])
    page.key("c")
    assert page.time() == pytest.approx(contacts[0]["t_s"])
    assert page.phase() == f"skip 1 of {summary['skips']}"
    check_stone(page, tr, page.time(), "launcher-contact-1", summary["scene"]["rock_radius_m"])
    assert page.errors == []


def test_default_replay_shows_the_arm_throw_and_the_stone_skip(default_page, default_run):
    out, summary = default_run
    r = summary["rockskip"]
    size = (out / "replay.html").stat().st_size
    tr = track(out)
    page = default_page
    print(f"default replay: {size / 1e6:.2f} MB, opened in {page.open_s:.2f} s "
          f"(page ready {page.page.evaluate('window.skipsim.loadMs'):.0f} ms after navigation)")
    assert size < 6e6

    page.key("f")
    page.click("button[data-event='release']")
    t = page.time()
    assert t == pytest.approx(r["release_time_s"])
    assert page.phase() == "flight"
    image = check_stone(page, tr, t, "default-release", summary["scene"]["rock_radius_m"])

    # the arm in the overview: its elbow link (link 4, orange) where the page poses it, and
    # not the stone's colour there
    page.key("v")
    image = page.shot("default-release-overview")
    # link 4 runs from its frame (the elbow) to link 5's: about its middle, within half the
    # link's radius (70 mm), the arm's own colours (its orange and grey, which of them depends
    # on the view)
    poses = page.page.evaluate("window.skipsim.linkPoses()")
    a, b = np.array(poses["iiwa_link_4"][:3]), np.array(poses["iiwa_link_5"][:3])
    vp = page.vp()
    middle = (a + b) / 2
    centre, _ = project(vp, middle)
    edge, _ = project(vp, middle + np.array([0.0, 0.0, 0.035]))
    r_px = np.linalg.norm(edge - centre)
    arm = lambda px: arm_like(px, page.colours)  # noqa: E731
    hits, seen = count(image, centre, r_px, arm)
    orange, _ = count(image, centre, r_px, page.colours["arm_orange"])
    print(f"default-release: link 4 at pixel {centre.round(1)} (radius {r_px:.1f} px): "
          f"{hits}/{seen} the arm's colours ({orange} orange)")
    assert hits >= 0.9 * seen, "the arm's link 4 is not drawn where it is posed"
    # at the release the arm is stretched out below 0.6 m: none of it 0.4 m above link 4
    above, _ = project(vp, middle + np.array([0.0, 0.0, 0.4]))
    miss, seen_above = count(image, above, r_px, arm)
    print(f"default-release: 0.4 m above link 4: {miss}/{seen_above} the arm's colours")
    assert miss <= 0.05 * seen_above
    page.key("f")

    page.key("c")
    assert page.time() == pytest.approx(r["contacts"][0]["t_s"])
    assert page.phase().startswith("skip 1 of") or page.phase() == "last contact"
    check_stone(page, tr, page.time(), "default-contact-1", summary["scene"]["rock_radius_m"])

    # the phases before the release are the planner's
    page.key("Home")
    assert page.phase() == "approach"
    page.key("v")
    page.shot("default-start")
    assert page.errors == []


def test_playback_runs_at_the_chosen_speed_and_pauses(default_page):
    page = default_page
    page.key("Home")
    page.page.select_option("#speed", "0.25")
    page.key(" ")
    assert page.page.evaluate("window.skipsim.playing()")
    # the run's time and the page's own clock (the last frame's timestamp) read together:
    # each frame advances the time by the speed times the frames' interval, so over any
    # stretch the time played is 0.25 of the page's clock however slowly frames come (a
    # busy machine draws fewer of them; the wall clock is not what the page promises)
    sample = "[window.skipsim.time(), window.skipsim.frameMs() / 1000]"
    t_a, clock_a = page.page.evaluate(sample)
    page.page.wait_for_timeout(1500)
    t_b, clock_b = page.page.evaluate(sample)
    page.key(" ")
    assert not page.page.evaluate("window.skipsim.playing()")
    played, clock = t_b - t_a, clock_b - clock_a
    print(f"playback at 0.25x: {played:.3f} s of the run in {clock:.3f} s of the page's clock")
    assert clock > 0, "no frame was drawn in 1.5 s"
    assert abs(played - 0.25 * clock) < 1e-9, (played, clock)
    paused = page.time()
    page.page.wait_for_timeout(300)
    assert page.time() == paused
    page.key("]")
    assert page.page.eval_on_selector("#speed", "s => s.value") == "0.5"
    assert page.errors == []


def test_a_replay_is_rebuilt_from_the_recorded_results(launcher_run, tmp_path):
    out, _ = launcher_run
    for f in ("replay.csv", "summary.json"):
        (tmp_path / f).write_bytes((out / f).read_bytes())
    r = subprocess.run([str(SKIPSIM), "replay", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "replay.html").read_bytes() == (out / "replay.html").read_bytes().replace(
        out.name.encode(), tmp_path.name.encode())
    (tmp_path / "replay.csv").write_text("time,arm.rock.p[1]\n0,oops\n")
    r = subprocess.run([str(SKIPSIM), "replay", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode != 0 and "not a number" in r.stderr


def test_no_replay_writes_none(tmp_path):
    run(ROOT / "scenarios" / "launcher.toml", tmp_path, "--no-replay", "--stop-time", "0.2")
    assert (tmp_path / "results.csv").is_file()
    assert not (tmp_path / "replay.csv").exists() and not (tmp_path / "replay.html").exists()


def test_a_sweep_writes_the_replay_of_chosen_points(tmp_path):
    """`skipsim sweep --replay 1`: the point's throw run again with the track, from the start
    of the pick (the base run's track joined to the throw's), and the same result as its row."""
    spec = tmp_path / "sweep.toml"
    spec.write_text(f"""scenario = "{ROOT / 'scenarios' / 'default.toml'}"
design = "grid"
throw_time = 10.0
[branch]
when = "planner.loaded"
hold = {{ "planner.hold_at_load_up" = true }}
go = {{ "planner.hold_at_load_up" = false }}
[factors]
"planner.release.speed" = {{ min = 3.5, max = 3.9, levels = 2 }}
""")
    out = tmp_path / "out"
    r = subprocess.run([str(SKIPSIM), "sweep", str(spec), "--out", str(out), "--quiet", "--replay", "1"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with open(out / "sweep.csv") as f:
        row = [x for x in csv.DictReader(f) if x["index"] == "1"][0]
    summary = json.loads((out / "replay-1" / "summary.json").read_text())
    assert summary["sweep_point"]["index"] == 1
    assert summary["skips"] == int(row["skips"])
    assert summary["distance_m"] == float(row["distance_m"])
    tr = track(out / "replay-1")
    approach = next(p["value"] for p in summary["scene"]["phases"] if p["name"] == "approach")
    assert tr["time"][0] == 0.0 and tr["planner.phase"][0] == approach, "the replay starts at the pick"
    assert np.all(np.diff(tr["time"]) > 0)
    assert (out / "replay-1" / "replay.html").stat().st_size > 1e6
    r = subprocess.run([str(SKIPSIM), "sweep", str(spec), "--out", str(out), "--quiet", "--replay", "7"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "indices 0 to 1" in r.stderr
