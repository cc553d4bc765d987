"""The planner FMU through fmpy: alone (its plan, an infeasible request), and coupled to the
arm FMU by a small Gauss-Seidel loop written here (planner reads the arm's outputs at t, then
the arm steps with the planner's commands): the whole pick and throw through FMI."""
import numpy as np

from conftest import Captured

ARM_TO_PLANNER = [("q[%d]" % i, "q[%d]" % i) for i in range(1, 8)] + \
    [("qd[%d]" % i, "qd[%d]" % i) for i in range(1, 8)] + \
    [("gripper.width", "gripper.width"), ("gripper.force", "gripper.force")] + \
    [("rock.p[%d]" % i, "rock.p[%d]" % i) for i in range(1, 4)] + \
    [("rock.quat[%d]" % i, "rock.quat[%d]" % i) for i in range(1, 5)] + \
    [("rock.v[%d]" % i, "rock.v[%d]" % i) for i in range(1, 4)]
PLANNER_TO_ARM = [("q_cmd[%d]" % i, "q_cmd[%d]" % i) for i in range(1, 8)] + \
    [("qd_cmd[%d]" % i, "qd_cmd[%d]" % i) for i in range(1, 8)] + \
    [("tau_ff[%d]" % i, "tau_ff[%d]" % i) for i in range(1, 8)] + \
    [("gripper.width_cmd", "gripper.width_cmd"), ("gripper.force_limit", "gripper.force_limit")]


def start(c, params=None):
    c.fmu.instantiate(callbacks=c.callbacks, loggingOn=True)
    c.fmu.setDebugLogging(True, ["logEvents"])
    c.fmu.setupExperiment(startTime=0.0)
    c.fmu.enterInitializationMode()
    for name, value in (params or {}).items():
        if isinstance(value, bool):
            c.fmu.setBoolean([c.vr[name]], [value])
        else:
            c.fmu.setReal([c.vr[name]], [value])
    return c


def test_planner_alone_plans_at_initialisation(captured):
    p = start(captured("planner"), {"release.speed": 2.0})
    p.fmu.exitInitializationMode()
    ok = p.fmu.getBoolean([p.vr["plan.ok"]])[0]
    v = p.fmu.getReal([p.vr["release.planned_v[%d]" % i] for i in (1, 2, 3)])
    duration = p.fmu.getReal([p.vr["plan.duration"]])[0]
    print(f"2 m/s: ok {ok}, planned release velocity {v}, throw {duration:.3f} s")
    assert ok
    assert abs(np.linalg.norm(v) - 2.0) <= 0.02 * 2.0
    assert any("throw planned" in m for _, _, m in p.messages)
    # holding the inputs at their start values, the arm is told to move: the approach
    for k in range(10):
        p.fmu.doStep(k * 1e-3, 1e-3)
    assert p.fmu.getInteger([p.vr["phase"]])[0] == p.items("phase")["approach"]


def test_an_infeasible_throw_is_refused_with_the_largest_feasible_speed(captured):
    p = start(captured("planner"), {"release.speed": 9.0})
    p.fmu.exitInitializationMode()
    ok = p.fmu.getBoolean([p.vr["plan.ok"]])[0]
    vmax = p.fmu.getReal([p.vr["plan.max_speed"]])[0]
    reasons = [m for _, _, m in p.messages if "infeasible" in m]
    print(f"9 m/s: ok {ok}, largest feasible {vmax:.2f} m/s; logged: {reasons}")
    assert not ok
    assert 2.0 < vmax < 9.0
    assert reasons and "largest feasible" in reasons[0]


def test_out_of_range_parameters_are_refused(captured):
    p = captured("planner")
    p.fmu.instantiate(callbacks=p.callbacks)
    p.fmu.setupExperiment(startTime=0.0)
    p.fmu.enterInitializationMode()
    try:
        p.fmu.setReal([p.vr["release.speed"]], [-1.0])
        raised = False
    except Exception:
        raised = True
    assert raised
    assert any("release.speed" in m for m in p.errors())


def test_planner_and_arm_fmus_pick_and_throw_through_fmi(captured):
    dt = 1e-3
    arm = start(captured("arm", instance_name="arm"))
    planner = start(captured("planner", instance_name="planner"), {"release.speed": 3.0})
    arm.fmu.exitInitializationMode()
    # the planner's inputs from the arm's initial outputs, then its initialisation
    a2p = [(arm.vr[a], planner.vr[p]) for a, p in ARM_TO_PLANNER]
    p2a = [(planner.vr[p], arm.vr[a]) for p, a in PLANNER_TO_ARM]

    def copy(src, dst, pairs):
        vals = src.fmu.getReal([s for s, _ in pairs])
        dst.fmu.setReal([d for _, d in pairs], vals)

    copy(arm, planner, a2p)
    planner.fmu.exitInitializationMode()
    planned = np.array(planner.fmu.getReal([planner.vr["release.planned_v[%d]" % i] for i in (1, 2, 3)]))
    phases = []
    free_v = None
    released_at = None
    t = 0.0
    vr_phase = planner.vr["phase"]
    item = planner.items("phase")
    name = {v: k for k, v in item.items()}
    vr_grasped = arm.vr["rock.grasped"]
    vr_rock_v = [arm.vr["rock.v[%d]" % i] for i in (1, 2, 3)]
    while t < 40.0:
        copy(arm, planner, a2p)
        planner.fmu.doStep(t, dt)
        copy(planner, arm, p2a)
        arm.fmu.doStep(t, dt)
        t += dt
        phase = planner.fmu.getInteger([vr_phase])[0]
        if not phases or phases[-1] != phase:
            phases.append(phase)
        if name[phase] == "released" and released_at is None:
            released_at = t
        if released_at is not None and free_v is None and not arm.fmu.getBoolean([vr_grasped])[0]:
            free_v = np.array(arm.fmu.getReal(vr_rock_v))
        if name[phase] == "idle":
            break
    for _, _, m in planner.messages:
        print("   ", m)
    err = np.linalg.norm(free_v - planned) / np.linalg.norm(planned)
    print(f"through FMI: phases {phases}; planned {planned}, rock free with {free_v} "
          f"({100 * err:.2f} % off) at {t:.2f} s")
    assert [name[p] for p in phases] == ["approach", "drag", "pre-grasp", "grasp", "lift",
                                         "load-up", "throw", "released", "idle"]
    assert not planner.fmu.getBoolean([planner.vr["failed"]])[0]
    assert err < 0.02
