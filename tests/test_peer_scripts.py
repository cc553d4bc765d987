"""The parts of the peer benchmarks (scripts/bench-arm-vs-mujoco.py, scripts/bench-planner-vs-drake.py)
that need no peer: they are how the speed claims of docs/arm.md and docs/planner.md are
checked, so CI keeps them running. MuJoCo's model is written from the project's URDFs and
parsed back (bodies, joints with their limits and armature, masses, actuators); Drake's
problem data and the project's own answers come from `planner --example peer`."""
import importlib.util
import json
import math
import subprocess
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "models" / "data"
DRAKE = "{http://drake.mit.edu}"


EXAMPLES = ROOT / "target" / "release" / "examples"


def script(name):
    """A benchmark script imported as a module (its peer is only imported in its main)."""
    spec = importlib.util.spec_from_file_location(name.replace("-", "_"), ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def built(example, args, stdin=None):
    """The example `cargo test --workspace --release` built, run as the script's `cargo run`
    would (that one resolves the crate's own features and rebuilds it: minutes in CI)."""
    exe = EXAMPLES / example
    assert exe.is_file(), f"{exe} missing: cargo test --workspace --release builds it"
    return subprocess.run([str(exe), *args], cwd=ROOT, input=stdin, capture_output=True,
                          text=True, check=True).stdout


def test_the_mujoco_model_has_the_urdfs_bodies_joints_limits_and_masses():
    bench = script("bench-arm-vs-mujoco")
    stone = [0.055, 0.035, 0.006]
    bench.rust = lambda args: json.loads(built("swing", args))
    desc = bench.rust(["--describe", "--stone", ",".join(map(str, stone))])
    scene = tomllib.loads((DATA / "scene.toml").read_text())
    model = ET.fromstring(bench.mjcf(desc, scene, stone, 1e-3))
    bodies = {b.get("name"): b for b in model.iter("body")}
    joints = {j.get("name"): j for j in model.iter("joint")}
    expected_joints = 0
    for urdf in ("iiwa7.urdf", "wsg_50.urdf"):
        root = ET.parse(DATA / urdf).getroot()
        armature = {}
        for tr in root.findall("transmission"):
            act = tr.find("actuator")
            gear = float(act.find(f"{DRAKE}gear_ratio").get("value"))
            armature[tr.find("joint").get("name")] = gear * gear * float(act.find(f"{DRAKE}rotor_inertia").get("value"))
        for link in root.findall("link"):
            body = bodies[link.get("name")]
            mass = float(body.find("inertial").get("mass"))
            assert mass == float(link.find("inertial/mass").get("value")), link.get("name")
        for j in root.findall("joint"):
            if j.get("type") == "fixed":
                continue
            expected_joints += 1
            mj = joints[j.get("name")]
            lim = j.find("limit")
            lo, hi = map(float, mj.get("range").split())
            assert (lo, hi) == (float(lim.get("lower")), float(lim.get("upper"))), j.get("name")
            assert mj.get("type") == {"revolute": "hinge", "prismatic": "slide"}[j.get("type")]
            assert math.isclose(float(mj.get("armature")), armature.get(j.get("name"), 0.0), rel_tol=1e-12)
            child = bodies[j.find("child").get("link")]
            assert child.find("joint") is mj, f"{j.get('name')} moves {j.find('child').get('link')}"
    # the arm's seven joints and the WSG's two fingers, and the stone's free joint
    assert expected_joints == 9 and len(joints) == 9
    assert len(list(model.iter("freejoint"))) == 1
    stone_geom = bodies["stone"].find("geom")
    assert float(stone_geom.get("mass")) == stone[0]
    assert list(map(float, stone_geom.get("size").split())) == [stone[1], stone[2] / 2]
    acts = list(model.find("actuator"))
    assert [a.get("joint") for a in acts] == [f"iiwa_joint_{i}" for i in range(1, 8)] + \
        ["wsg_left_finger_joint", "wsg_right_finger_joint"]
    assert [float(a.get("kp")) for a in acts[:7]] == desc["kp"]


def test_drakes_requests_and_our_answers_come_from_the_peer_example():
    bench = script("bench-planner-vs-drake")
    bench.peer = lambda args, stdin=None: built("peer", args, stdin)
    desc = json.loads(bench.peer(["describe"]))
    for robot in ("iiwa7", "iiwa14"):
        d = desc[robot]
        assert Path(d["urdf"]).is_file(), d["urdf"]
        assert len(d["q_load"]) == 7
        for frame in ("base", "grasp_in_link7", "grasp_at_load_up"):
            assert len(d[frame]["wxyz"]) == 4 and len(d[frame]["xyz"]) == 3
            assert math.isclose(sum(x * x for x in d[frame]["wxyz"]), 1.0, rel_tol=1e-9)
    requests = [dict(robot=r, height=0.5, speed=2.0, attack_deg=20.0, limits=True, repeats=1)
                for r in ("iiwa7", "iiwa14")]
    answers = [json.loads(line) for line in
               bench.peer(["solve"], "\n".join(json.dumps(r) for r in requests)).splitlines() if line.strip()]
    assert len(answers) == 2
    for a in answers:
        assert a["ok"], a
        assert 0.2 <= a["duration_s"] <= 2.5 and a["solve_ms"] > 0
