#!/usr/bin/env python3
"""The throw optimiser against Drake's KinematicTrajectoryOptimization + SNOPT (a benchmark,
not part of CI).

Installs pydrake from PyPI into its own venv (.venv-drake, not the test venv), then solves the
same requests with both and prints, side by side in one run, each solver's success and solve
time and the ratio. The requests: iiwa7 and iiwa14, the planner's load-up posture at rest, the
grasp point released at s = 0.6 of a 10-control-point cubic B-spline at the given height
(5 mm) and velocity (2 %, heading +x, horizontal), the rock's axis (the grasp frame's x) along
the face normal pitched by the attack angle (0.02 rad), rest at the end, duration 0.2-2.5 s,
minimising the duration; with the limits on, joint position, velocity and acceleration bounds,
with them off none. No keep-out and no tumble limit (Drake's side has no counterpart set up).

Drake's problem is built from the numbers `cargo run --release -p planner --example peer --
describe` prints (base pose, grasp frame in iiwa_link_7, limits, load-up), on the project's
own URDFs. The release velocity is a constraint on [control points at s = 0.6, duration]
evaluated with an autodiff MultibodyPlant (J(q) qdot with qdot = q'(s) / T). Success on both
sides is judged on the returned trajectory with the same checks (release height, speed, angle;
limits sampled every millisecond; 1e-5 beyond a tolerance allowed, since SNOPT meets its
constraints to 1e-6 and puts the release on the tolerance's edge), not on the solver's flag:
SNOPT can report "cannot be improved" (info 41) at a feasible point. Each solve is timed as the
best of --repeats runs.

    scripts/bench-planner-vs-drake.py [--repeats N] [--quick]
"""

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv-drake"


def ensure_venv():
    """Re-runs this script in .venv-drake (created with drake, numpy from PyPI if needed)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import peer_venv

    peer_venv.ensure(VENV, ["drake", "numpy"])


def peer(args, stdin=None):
    cmd = ["cargo", "run", "--release", "--quiet", "-p", "planner", "--example", "peer", "--", *args]
    out = subprocess.run(cmd, cwd=ROOT, input=stdin, capture_output=True, text=True, check=True)
    return out.stdout


def normal(attack):
    # the face normal pitched by the attack angle along the heading +x
    return [-math.sin(attack), 0.0, math.cos(attack)]


class DrakeThrow:
    """Drake's KinematicTrajectoryOptimization for one arm."""

    def __init__(self, desc):
        import numpy as np
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.common.eigen_geometry import Quaternion
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant
        from pydrake.multibody.tree import FixedOffsetFrame

        self.np = np
        self.desc = desc
        plant = MultibodyPlant(0.0)
        parser = Parser(plant)
        parser.package_map().PopulateFromFolder(str(Path(desc["urdf"]).parent))
        (model,) = parser.AddModels(desc["urdf"])

        def transform(p):
            w, x, y, z = p["wxyz"]
            return RigidTransform(RotationMatrix(Quaternion(w, x, y, z)), p["xyz"])

        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("iiwa_link_0", model),
                         transform(desc["base"]))
        self.grasp = plant.AddFrame(FixedOffsetFrame(
            "grasp", plant.GetFrameByName("iiwa_link_7", model), transform(desc["grasp_in_link7"])))
        plant.Finalize()
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.ad_plant = plant.ToAutoDiffXd()
        self.ad_context = self.ad_plant.CreateDefaultContext()
        self.ad_grasp = self.ad_plant.GetFrameByName("grasp")
        self.q_load = np.array(desc["q_load"])
        # the frames agree with the project's: the grasp point at the load-up
        plant.SetPositions(self.context, self.q_load)
        p = self.grasp.CalcPoseInWorld(self.context).translation()
        expect = np.array(desc["grasp_at_load_up"]["xyz"])
        assert np.linalg.norm(p - expect) < 1e-9, (p, expect)

    def release(self, q, qdot):
        np = self.np
        from pydrake.multibody.tree import JacobianWrtVariable
        self.plant.SetPositions(self.context, q)
        X = self.grasp.CalcPoseInWorld(self.context)
        J = self.plant.CalcJacobianTranslationalVelocity(
            self.context, JacobianWrtVariable.kQDot, self.grasp, [0, 0, 0],
            self.plant.world_frame(), self.plant.world_frame())
        return X.translation(), J @ qdot, X.rotation().matrix()[:, 0]

    def solve(self, height, speed, attack, limits, repeats):
        np = self.np
        from pydrake.planning import KinematicTrajectoryOptimization
        from pydrake.multibody.inverse_kinematics import (
            AngleBetweenVectorsConstraint, PositionConstraint)
        from pydrake.multibody.tree import JacobianWrtVariable
        from pydrake.solvers import SnoptSolver
        from pydrake.trajectories import BsplineTrajectory

        d = self.desc
        n_cp = d["control_points"]
        s_r = d["release_s"]
        tol = d["tolerances"]
        lim = d["limits"]
        plant, ctx = self.plant, self.context
        nd = np.array(normal(attack))
        vd = np.array([speed, 0.0, 0.0])
        best_time, ok, result = math.inf, False, None
        for _ in range(repeats):
            trajopt = KinematicTrajectoryOptimization(7, n_cp, 4)
            prog = trajopt.get_mutable_prog()
            trajopt.AddDurationCost(1.0)
            trajopt.AddPathEnergyCost(1e-2)
            trajopt.AddDurationConstraint(*d["durations"])
            if limits:
                trajopt.AddPositionBounds([l["lower"] for l in lim], [l["upper"] for l in lim])
                trajopt.AddVelocityBounds([-l["velocity"] for l in lim], [l["velocity"] for l in lim])
                acc = [l["acceleration"] or 1e9 for l in lim]
                trajopt.AddAccelerationBounds([-a for a in acc], acc)
            trajopt.AddPathPositionConstraint(self.q_load, self.q_load, 0)
            trajopt.AddPathVelocityConstraint(np.zeros(7), np.zeros(7), 0)
            trajopt.AddPathVelocityConstraint(np.zeros(7), np.zeros(7), 1)
            h = tol["height"]
            trajopt.AddPathPositionConstraint(PositionConstraint(
                plant, plant.world_frame(), [-np.inf, -np.inf, height - h],
                [np.inf, np.inf, height + h], self.grasp, [0, 0, 0], ctx), s_r)
            trajopt.AddPathPositionConstraint(AngleBetweenVectorsConstraint(
                plant, plant.world_frame(), nd, self.grasp, [1.0, 0.0, 0.0], 0.0, tol["angle"], ctx),
                s_r)
            # the release velocity J(q) q'(s_r) / T, on the control points active at s_r and T
            basis = trajopt.basis()
            eps = 1e-7
            b0 = np.array([basis.EvaluateBasisFunctionI(i, s_r) for i in range(n_cp)])
            b1 = np.array([(basis.EvaluateBasisFunctionI(i, s_r + eps)
                            - basis.EvaluateBasisFunctionI(i, s_r - eps)) / (2 * eps)
                           for i in range(n_cp)])
            active = [i for i in range(n_cp) if abs(b0[i]) > 0 or abs(b1[i]) > 1e-9]
            cps = trajopt.control_points()
            T = trajopt.duration()
            ad_plant, ad_ctx, ad_grasp = self.ad_plant, self.ad_context, self.ad_grasp

            def velocity(x):
                P = x[:-1].reshape((len(active), 7))
                q = sum(b0[i] * P[k] for k, i in enumerate(active))
                dq = sum(b1[i] * P[k] for k, i in enumerate(active))
                qdot = dq / x[-1]
                if x.dtype == float:
                    _, v, _ = self.release(q, qdot)
                    return v
                ad_plant.SetPositions(ad_ctx, q)
                J = ad_plant.CalcJacobianTranslationalVelocity(
                    ad_ctx, JacobianWrtVariable.kQDot, ad_grasp, [0, 0, 0],
                    ad_plant.world_frame(), ad_plant.world_frame())
                return J.dot(qdot)

            band = tol["speed"] * speed / math.sqrt(3)
            xs = np.concatenate([cps[:, i] for i in active] + [[T]])
            prog.AddConstraint(velocity, vd - band, vd + band, xs)
            trajopt.SetInitialGuess(
                BsplineTrajectory(basis, [self.q_load.reshape((7, 1))] * n_cp))
            start = time.perf_counter()
            result = SnoptSolver().Solve(prog)
            best_time = min(best_time, time.perf_counter() - start)
        traj = trajopt.ReconstructTrajectory(result)
        why = self.check(traj, height, speed, nd, limits)
        return best_time * 1e3, why, traj.end_time(), result.get_solver_details().info

    def check(self, traj, height, speed, nd, limits):
        """The project's acceptance of a throw, on Drake's trajectory: None, or what fails."""
        np = self.np
        d = self.desc
        tol = d["tolerances"]
        T = traj.end_time()
        t_r = d["release_s"] * T
        q = traj.value(t_r).ravel()
        qdot = traj.EvalDerivative(t_r, 1).ravel()
        p, v, axis = self.release(q, qdot)
        angle = min(math.acos(max(-1.0, min(1.0, float(axis @ nd)))),
                    math.acos(max(-1.0, min(1.0, float(-axis @ nd)))))
        # SNOPT meets its constraints to its feasibility tolerance (1e-6) and puts Drake's
        # release on the tolerance's edge: the checks allow that much beyond it
        ok = (abs(p[2] - height) <= tol["height"] + 1e-5
              and np.linalg.norm(v - np.array([speed, 0, 0])) <= tol["speed"] * speed * (1 + 1e-4)
              and angle <= tol["angle"] + 1e-5)
        if not ok:
            return (f"release: height {p[2]:.4f} m, velocity {np.round(v, 3)} m/s, "
                    f"face {angle:.4f} rad off")
        if limits:
            lim = d["limits"]
            for t in np.linspace(0.0, T, int(math.ceil(T / 1e-3)) + 1):
                q = traj.value(t).ravel()
                qd = traj.EvalDerivative(t, 1).ravel()
                qdd = traj.EvalDerivative(t, 2).ravel()
                for j, l in enumerate(lim):
                    a = l["acceleration"] or math.inf
                    if (q[j] < l["lower"] - 1e-5 or q[j] > l["upper"] + 1e-5
                            or abs(qd[j]) > l["velocity"] * (1 + 1e-5)
                            or abs(qdd[j]) > a * (1 + 1e-5)):
                        return (f"joint {j + 1} at t = {t:.3f} s: q {q[j]:.3f}, qd {qd[j]:.3f}, "
                                f"qdd {qdd[j]:.2f} against {l}")
        return None


def main():
    ensure_venv()
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="fewer requests")
    args = ap.parse_args()
    desc = json.loads(peer(["describe"]))
    requests = []
    for robot in ["iiwa7", "iiwa14"]:
        for height in ([0.5] if args.quick else [0.3, 0.5]):
            for speed in ([2.0, 3.0] if args.quick else [1.0, 2.0, 3.0, 4.0]):
                requests.append(dict(robot=robot, height=height, speed=speed, attack_deg=20.0,
                                     limits=True))
            for speed in ([10.0] if args.quick else [10.0, 25.0]):
                requests.append(dict(robot=robot, height=height, speed=speed, attack_deg=20.0,
                                     limits=False))
    for r in requests:
        r["repeats"] = args.repeats
    ours = [json.loads(l) for l in
            peer(["solve"], "\n".join(json.dumps(r) for r in requests)).splitlines() if l.strip()]
    drake = {name: DrakeThrow(desc[name]) for name in ["iiwa7", "iiwa14"]}
    from importlib.metadata import version
    print(f"skipsim SCP (clarabel) vs Drake {version('drake')} KinematicTrajectoryOptimization + "
          f"SNOPT; best of {args.repeats} solves each; ok = the trajectory meets the release "
          f"conditions and the limits sampled at 1 ms")
    print(f"{'robot':7} {'h (m)':>5} {'v (m/s)':>7} {'limits':>6} | {'ours':>4} {'ms':>8} {'T (s)':>6} "
          f"| {'Drake':>5} {'ms':>8} {'T (s)':>6} | {'Drake/ours':>10}")
    rows = []
    for r, o in zip(requests, ours):
        d_ms, why, d_T, info = drake[r["robot"]].solve(
            r["height"], r["speed"], math.radians(r["attack_deg"]), r["limits"], args.repeats)
        d_ok = why is None
        rows.append((r, o, d_ms, d_ok, d_T))
        print(f"{r['robot']:7} {r['height']:5.2f} {r['speed']:7.1f} {'on' if r['limits'] else 'off':>6} | "
              f"{'yes' if o['ok'] else 'no':>4} {o['solve_ms']:8.1f} {o['duration_s']:6.3f} | "
              f"{'yes' if d_ok else 'no':>5} {d_ms:8.1f} {d_T:6.3f} | {d_ms / o['solve_ms']:10.1f}"
              f"  (SNOPT info {info}{'; ' + why if why else ''})",
              flush=True)
    both = [(o["solve_ms"], d) for r, o, d, dok, _ in rows if o["ok"] and dok]
    if both:
        ratio = sorted(d / o for o, d in both)
        print(f"solved by both: {len(both)} of {len(rows)}; Drake/ours time ratio median "
              f"{ratio[len(ratio) // 2]:.1f} (min {ratio[0]:.1f}, max {ratio[-1]:.1f})")
    print(f"solved: ours {sum(o['ok'] for _, o, *_ in rows)} of {len(rows)}, "
          f"Drake {sum(dok for *_, dok, _ in rows)} of {len(rows)}")


if __name__ == "__main__":
    main()
