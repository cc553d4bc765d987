#!/usr/bin/env python3
"""The arm world against MuJoCo on the same scene (a benchmark, not part of CI).

Installs mujoco from PyPI into its own venv (.venv-mujoco, not the test venv), builds the same
scene in both and runs the same experiment, printing side by side in one run each engine's
cost per physics step and per simulated second, the slip of the stone along the pads and the
release velocity against the hand's, and the ratio of the costs.

The scene: the iiwa7 of models/data/iiwa7.urdf (its inertias, joint frames, limits and
armature = gear ratio^2 x rotor inertia), the WSG 50 of models/data/wsg_50.urdf mounted as
models/data/scene.toml says, the table box, and a stone (by default the default scenario's
55 g, 70 mm across, 6 mm thick). The MJCF is written here from those files; the numbers the
experiment is made of (servo gains, effort limits, the swing, the grasp) come from
`cargo run --release -p arm --example swing -- --describe`, so both sides run one experiment.

The experiment (fmus/arm/src/swing.rs): the stone placed between the finger pads, squeezed at
40 N for 0.3 s, then shoulder, elbow and wrist pitch swing forward and back (--cycles times)
with raised-cosine velocity bumps peaking at 92 % of the velocity limits (4.1 m/s at the grasp
point), and a last forward swing at whose peak the fingers open. Slip: the largest
displacement of the stone's centre in the grasp frame while held. Release: the stone's
velocity the step after it left the pads against the grasp point's velocity the step it left.

MuJoCo's side, mirroring the Rust servo: one position actuator per joint with the Rust gains
(ctrl = q_cmd + kd/kp qd_cmd gives kp (q_cmd - q) + kd (qd_cmd - qd) exactly), its force
clipped to the published effort; gravity compensation of the arm and gripper bodies by
MuJoCo's gravcomp (exact, added outside the clip: the Rust servo clips PD + gravity together,
which only differs when an effort saturates); fingers as position actuators on each opening
towards half the commanded width, force-limited to 40 N. MuJoCo's settings for grasping:
implicitfast integrator, elliptic friction cones, impratio 10, contact solref at twice the
step (the stiffest MuJoCo allows), several contact points per pair (multiccd). The cost is
the wall time of mujoco.rollout over the held part (the same controls, stepped in C; also
shown: mj_step called from Python each step, which adds the call's cost), the Rust cost that
of World::step (servo, gravity torques and rapier's step).

    scripts/bench-arm-vs-mujoco.py [--steps 1e-3,5e-4,2.5e-4] [--cycles 2] [--stone m,r,t]
"""

import argparse
import json
import math
import subprocess
import sys
import time
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv-mujoco"
DATA = ROOT / "models" / "data"
DRAKE = "{http://drake.mit.edu}"


def ensure_venv():
    """Re-runs this script in .venv-mujoco (created with mujoco, numpy from PyPI if needed)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import peer_venv

    peer_venv.ensure(VENV, ["mujoco", "numpy"])


def rust(args):
    cmd = ["cargo", "run", "--release", "--quiet", "-p", "arm", "--example", "swing", "--", *args]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def rpy_quat(rpy):
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) as a MuJoCo quaternion (w x y z)."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def fmt(v):
    return " ".join(repr(float(x)) for x in v)


def origin(el):
    o = el.find("origin") if el is not None else None
    xyz = [float(x) for x in o.get("xyz", "0 0 0").split()] if o is not None else [0.0] * 3
    rpy = [float(x) for x in o.get("rpy", "0 0 0").split()] if o is not None else [0.0] * 3
    return xyz, rpy


# collision classes as in fmus/arm/src/world.rs: the arm does not collide with itself, the
# fingers do not collide with the arm; both touch the table and the stone
ARM, FINGERS, TABLE, ROCK = 1, 2, 4, 8


def geoms(link, cls, friction):
    out = []
    for c in link.findall("collision"):
        xyz, rpy = origin(c)
        g = c.find("geometry")[0]
        attrs = f'pos="{fmt(xyz)}" quat="{fmt(rpy_quat(rpy))}" contype="{cls}" conaffinity="0" friction="{friction} 0.005 0.0001"'
        if g.tag == "capsule":
            size = f'{g.get("radius")} {float(g.get("length")) / 2}'
        elif g.tag == "box":
            size = fmt(float(x) / 2 for x in g.get("size").split())
        elif g.tag == "cylinder":
            size = f'{g.get("radius")} {float(g.get("length")) / 2}'
        elif g.tag == "sphere":
            size = g.get("radius")
        else:
            raise ValueError(f"collision shape {g.tag}")
        out.append(f'<geom type="{g.tag}" size="{size}" {attrs} mass="0"/>')
    return out


def rpy_matrix(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def inertial(link):
    i = link.find("inertial")
    xyz, rpy = origin(i)
    m = i.find("mass").get("value")
    t = {k: float(v) for k, v in i.find("inertia").attrib.items()}
    I = [[t["ixx"], t["ixy"], t["ixz"]], [t["ixy"], t["iyy"], t["iyz"]], [t["ixz"], t["iyz"], t["izz"]]]
    # the inertia is given in the inertial origin's frame; MuJoCo wants it in the body's
    R = rpy_matrix(rpy)
    B = [[sum(R[a][k] * I[k][l] * R[b][l] for k in range(3) for l in range(3)) for b in range(3)] for a in range(3)]
    full = [B[0][0], B[1][1], B[2][2], B[0][1], B[0][2], B[1][2]]
    return f'<inertial pos="{fmt(xyz)}" mass="{m}" fullinertia="{fmt(full)}"/>'


def mjcf(desc, scene, stone, step, noslip=0):
    robot = ET.parse(DATA / f"{scene['robot']['model']}.urdf").getroot()
    # the benchmark's hand is the WSG 50 (its fingers and actuators below), whichever hand the
    # scene's default is
    gripper = ET.parse(DATA / "wsg_50.urdf").getroot()
    armature = {}
    for tr in robot.findall("transmission"):
        joint = tr.find("joint").get("name")
        act = tr.find("actuator")
        gear = float(act.find(f"{DRAKE}gear_ratio").get("value"))
        rotor = float(act.find(f"{DRAKE}rotor_inertia").get("value"))
        armature[joint] = gear * gear * rotor

    def tree(urdf, cls, friction, gravcomp, root, extra):
        links = {l.get("name"): l for l in urdf.findall("link")}
        children = {}
        for j in urdf.findall("joint"):
            children.setdefault(j.find("parent").get("link"), []).append(j)

        def body(name, pos, quat, joint_xml):
            link = links[name]
            parts = [f'<body name="{name}" pos="{fmt(pos)}" quat="{fmt(quat)}" gravcomp="{gravcomp}">']
            parts += joint_xml
            parts.append(inertial(link))
            parts += geoms(link, cls(name), friction(name))
            for j in children.get(name, []):
                xyz, rpy = origin(j)
                axis = j.find("axis").get("xyz")
                lim = j.find("limit")
                jname = j.get("name")
                kind = {"revolute": "hinge", "prismatic": "slide"}[j.get("type")]
                damping = j.find("dynamics").get("damping", "0") if j.find("dynamics") is not None else "0"
                jx = [f'<joint name="{jname}" type="{kind}" axis="{axis}" limited="true" '
                      f'range="{lim.get("lower")} {lim.get("upper")}" damping="{damping}" '
                      f'armature="{armature.get(jname, 0.0)}"/>']
                parts += body(j.find("child").get("link"), xyz, rpy_quat(rpy), jx)
            parts += extra.get(name, [])
            parts.append("</body>")
            return parts

        return body(root, *root_pose[root], [])

    g = scene["gripper"]
    fingers = {"wsg_left_finger", "wsg_right_finger"}
    root_pose = {
        "iiwa_link_0": (scene["robot"]["base_xyz"], rpy_quat(scene["robot"]["base_rpy"])),
        "wsg_body": (g["xyz"], rpy_quat(g["rpy"])),
    }
    grasp = desc["grasp_xyz"]
    wsg = tree(gripper, lambda n: FINGERS if n in fingers else ARM,
               lambda n: 1.0 if n in fingers else 0.5, 1, "wsg_body",
               {"wsg_body": [f'<site name="grasp" pos="{fmt(grasp)}"/>']})
    arm = tree(robot, lambda n: ARM, lambda n: 0.5, 1, "iiwa_link_0", {g["parent"]: wsg})
    # the root link is fixed: drop nothing, it simply has no joint
    t = scene["table"]
    mass, radius, thickness = stone
    acts = []
    for i in range(7):
        kp, kd, eff = desc["kp"][i], desc["kd"][i], desc["effort_limits"][i]
        acts.append(f'<position joint="iiwa_joint_{i + 1}" kp="{kp}" kv="{kd}" '
                    f'forcelimited="true" forcerange="{-eff} {eff}" ctrllimited="false"/>')
    for f in ("wsg_left_finger_joint", "wsg_right_finger_joint"):
        acts.append(f'<position joint="{f}" kp="{desc["finger_kp"]}" kv="{desc["finger_kd"]}" '
                    f'forcelimited="true" forcerange="{-desc["force_limit"]} {desc["force_limit"]}" ctrllimited="false"/>')
    solref = f"{2 * step} 1"
    return f"""<mujoco model="skipsim swing">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{step}" integrator="implicitfast" cone="elliptic" impratio="10" noslip_iterations="{noslip}" gravity="0 0 -9.81">
    <flag multiccd="enable"/>
  </option>
  <default><geom solref="{solref}" solimp="0.95 0.99 0.001"/></default>
  <worldbody>
    {"".join(arm)}
    <body name="table" pos="{fmt(t["center"])}">
      <geom type="box" size="{fmt(x / 2 for x in t["size"])}" contype="{TABLE}" conaffinity="{ARM | FINGERS | ROCK}" friction="{t["friction"]} 0.005 0.0001"/>
    </body>
    <body name="stone">
      <freejoint name="stone"/>
      <geom type="cylinder" size="{radius} {thickness / 2}" mass="{mass}" contype="{ROCK}" conaffinity="{ARM | FINGERS | TABLE}" friction="{scene["rock"]["friction"]} 0.005 0.0001"/>
    </body>
  </worldbody>
  <actuator>{"".join(acts)}</actuator>
</mujoco>"""


def swing_command(desc, cycles, t):
    """fmus/arm/src/swing.rs swing_command: (q, qd, open)."""
    d = desc["swing_time"]
    peak = [desc["swing_peak_fraction"] * v * s for v, s in zip(desc["velocity_limits"], desc["swing_direction"])]
    swings = 2 * cycles
    k = min(int(math.floor(t / d)), swings)
    local = t - k * d
    done = d / 2 if k % 2 == 1 else 0.0
    sign = -1.0 if k % 2 == 1 else 1.0
    s = min(max(local / d, 0.0), 1.0)
    x = math.pi * s
    integral = d * (s / 2 - math.sin(2 * x) / (4 * math.pi))
    speed = math.sin(x) ** 2
    q = [q0 + p * (done + sign * integral) for q0, p in zip(desc["swing_start"], peak)]
    qd = [sign * p * speed for p in peak]
    return q, qd, t >= swings * d + d / 2


def mujoco_swing(desc, scene, stone, step, cycles, noslip=0):
    import mujoco
    import numpy as np

    model = mujoco.MjModel.from_xml_string(mjcf(desc, scene, stone, step, noslip))
    data = mujoco.MjData(model)
    jq = [model.jnt_qposadr[model.joint(f"iiwa_joint_{i + 1}").id] for i in range(7)]
    fq = [model.jnt_qposadr[model.joint(f).id] for f in ("wsg_left_finger_joint", "wsg_right_finger_joint")]
    stone_q = model.jnt_qposadr[model.joint("stone").id]
    stone_body = model.body("stone").id
    grasp = model.site("grasp").id
    gripper_body = model.body("wsg_body").id
    stone_geom = model.body_geomadr[stone_body]
    finger_geoms = [model.body_geomadr[model.body(f).id] for f in ("wsg_left_finger", "wsg_right_finger")]
    kp, kd = desc["kp"], desc["kd"]
    for i in range(7):
        data.qpos[jq[i]] = desc["swing_start"][i]
    for a in fq:
        data.qpos[a] = desc["width0"] / 2
    mujoco.mj_kinematics(model, data)
    # the stone centred in the grasp frame, its axis (body z) along the finger motion (gripper x)
    R = data.site_xmat[grasp].reshape(3, 3)
    axis_to_x = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], dtype=float).T  # body z -> grasp x
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (R @ axis_to_x).flatten())
    data.qpos[stone_q:stone_q + 3] = data.site_xpos[grasp]
    data.qpos[stone_q + 3:stone_q + 7] = quat
    mujoco.mj_forward(model, data)

    def command(q, qd, width):
        for i in range(7):
            data.ctrl[i] = q[i] + kd[i] / kp[i] * qd[i]
        data.ctrl[7] = data.ctrl[8] = min(max(width, 0.0), 0.11) / 2

    def in_grasp():
        R = data.site_xmat[grasp].reshape(3, 3)
        return R.T @ (data.xpos[stone_body] - data.site_xpos[grasp])

    def grasp_velocity():
        v = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, grasp, v, 0)
        return v[3:].copy()

    def grasped():
        fromto = np.zeros(6)
        return all(mujoco.mj_geomDistance(model, data, f, stone_geom, 1e-3, fromto) <= 1e-4
                   for f in finger_geoms)

    for _ in range(round(desc["settle_time"] / step)):
        command(desc["swing_start"], [0.0] * 7, 0.0)
        mujoco.mj_step(model, data)
    width = data.qpos[fq[0]] + data.qpos[fq[1]]
    assert grasped(), "MuJoCo: both fingers touch the stone"
    assert abs(width - stone[2]) < 1e-3, f"MuJoCo: closed on the faces: width {width}"
    before = in_grasp()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    settled = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, settled, spec)
    held_controls = []
    slip = shift = 0.0
    slip_vector = np.zeros(3)
    peak_speed = 0.0
    held_wall = 0.0
    held_steps = 0
    ee_leave = rock_after = None
    released = False
    n = round((2 * cycles + 1) * desc["swing_time"] / step)
    for k in range(n):
        t = (k + 1) * step
        q, qd, opening = swing_command(desc, cycles, t)
        command(q, qd, 0.11 if opening else 0.0)
        ee_v = grasp_velocity()
        was = grasped()
        start = time.perf_counter()
        mujoco.mj_step(model, data)
        if not opening:
            held_wall += time.perf_counter() - start
            held_steps += 1
            held_controls.append(data.ctrl.copy())
            d = in_grasp() - before
            if math.hypot(d[1], d[2]) > slip:
                slip = math.hypot(d[1], d[2])
                slip_vector = d
            shift = max(shift, abs(float(d[0])))
            peak_speed = max(peak_speed, float(np.linalg.norm(ee_v)))
        elif not released and was and not grasped():
            released = True
            ee_leave = ee_v
        elif released and rock_after is None:
            rock_after = data.qvel[model.jnt_dofadr[model.joint("stone").id]:][:3].copy()
    assert ee_leave is not None, "MuJoCo: the stone left the fingers"
    # the held part again, stepped in C by mujoco.rollout (the same controls, open loop): the
    # cost without a Python call per step
    from mujoco import rollout
    controls = np.array(held_controls)[None, :, :]
    rollout.rollout(model, data, settled[None, :], controls)  # warm-up
    start = time.perf_counter()
    rollout.rollout(model, data, settled[None, :], controls)
    c_wall = time.perf_counter() - start
    return {
        "engine": f"MuJoCo {mujoco.__version__}" + (f", noslip {noslip}" if noslip else ""),
        "step_s": step,
        "peak_speed": peak_speed,
        "slip_m": slip,
        "shift_m": shift,
        "slip_vector_m": [float(x) for x in slip_vector],
        "release_error": float(np.linalg.norm(rock_after - ee_leave) / np.linalg.norm(ee_leave)),
        "us_per_step_python_loop": held_wall / held_steps * 1e6,
        "us_per_step": c_wall / held_steps * 1e6,
        "s_per_simulated_s": c_wall / (held_steps * step),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", default="1e-3,5e-4,2.5e-4", help="physics steps (s), comma-separated")
    ap.add_argument("--cycles", type=int, default=2, help="swings forward and back before the release swing")
    ap.add_argument("--stone", default="0.055,0.035,0.006", help="mass (kg), radius (m), thickness (m)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per engine and step; the fastest counts")
    ap.add_argument("--print-mjcf", action="store_true", help="print MuJoCo's model and stop")
    args = ap.parse_args()
    ensure_venv()
    stone = [float(x) for x in args.stone.split(",")]
    scene = tomllib.loads((DATA / "scene.toml").read_text())
    desc = rust(["--describe", "--stone", args.stone])
    if args.print_mjcf:
        print(mjcf(desc, scene, stone, float(args.steps.split(",")[0])))
        return
    print(f"swing benchmark: iiwa7 + WSG 50 at {desc['force_limit']:.0f} N, stone {stone[0] * 1e3:.0f} g "
          f"{stone[1] * 2e3:.0f} mm x {stone[2] * 1e3:.0f} mm, {args.cycles} cycles + release swing; "
          f"cost while holding, best of {args.repeats}")
    print(f"{'engine':<40} {'step ms':>7} {'us/step':>8} {'s/sim s':>8} {'slip mm':>8} {'shift mm':>8} "
          f"{'release %':>9} {'peak m/s':>8}")
    for step in (float(s) for s in args.steps.split(",")):
        common = ["--step", repr(step), "--cycles", str(args.cycles), "--stone", args.stone,
                  "--repeat", str(args.repeats)]
        ours = rust(common)
        ours_velocity = rust(common + ["--velocity-friction"])
        ours_velocity["engine"] += ", velocity-level friction"
        runs = [mujoco_swing(desc, scene, stone, step, args.cycles) for _ in range(args.repeats)]
        theirs = min(runs, key=lambda r: r["us_per_step"])
        theirs["engine"] += " (rollout in C)"
        python_loop = dict(theirs, engine=f"{theirs['engine'].split(' (')[0]} (mj_step from Python)",
                           us_per_step=theirs["us_per_step_python_loop"],
                           s_per_simulated_s=theirs["us_per_step_python_loop"] * 1e-6 / step)
        for r in (ours, ours_velocity, theirs, python_loop):
            print(f"{r['engine']:<40} {step * 1e3:>7.2f} {r['us_per_step']:>8.1f} {r['s_per_simulated_s']:>8.4f} "
                  f"{r['slip_m'] * 1e3:>8.2f} {r['shift_m'] * 1e3:>8.2f} {r['release_error'] * 100:>9.2f} "
                  f"{r['peak_speed']:>8.2f}")
        print(f"{'  cost ratio (skipsim / MuJoCo)':<40} {'':>7} {ours['us_per_step'] / theirs['us_per_step']:>8.2f}")


if __name__ == "__main__":
    main()
