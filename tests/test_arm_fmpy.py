"""The arm FMU as a whole, driven by fmpy (issue 3's acceptance, the parts that have landed)."""
import numpy as np
from fmpy import simulate_fmu

from conftest import fmu_path, quat_mul

Q = [f"q[{i}]" for i in range(1, 8)]
TAU = [f"tau[{i}]" for i in range(1, 8)]
EFFORT_IIWA7 = np.array([176, 176, 110, 110, 110, 40, 40.0])


def test_holds_q0_for_five_seconds_within_a_milliradian():
    r = simulate_fmu(fmu_path("arm"), stop_time=5.0, step_size=0.01, output_interval=0.01,
                     output=Q + TAU)
    q = np.array([r[n] for n in Q]).T
    q0 = q[0]
    err = np.abs(q - q0).max()
    print(f"largest joint error holding q0 for 5 s: {err:.3e} rad")
    assert err < 1e-3
    tau = np.array([r[n] for n in TAU]).T
    assert np.all(np.abs(tau) <= EFFORT_IIWA7 + 1e-9)
    assert np.abs(tau[-1]).max() > 1.0, "gravity is being held"


def test_torques_stay_within_the_published_efforts_under_a_violent_command():
    # a step of 1 rad on every joint with stiff gains: the servo saturates at the efforts
    t = np.array([0.0, 0.1, 0.1000001, 1.0])
    q0 = np.array([-np.pi / 2, 0.14, 0.0, -1.51, 0.0, 1.49, 0.0])
    rows = []
    for ti in t:
        q = q0 + (0.5 if ti > 0.1 else 0.0)
        rows.append((ti, *q))
    signal = np.array(rows, dtype=[("time", float)] + [(f"q_cmd[{i}]", float) for i in range(1, 8)])
    r = simulate_fmu(fmu_path("arm"), stop_time=1.0, step_size=0.005, output_interval=0.005,
                     input=signal, output=TAU, start_values={f"servo.kp[{i}]": 1e5 for i in range(1, 8)})
    tau = np.array([r[n] for n in TAU]).T
    ratio = (np.abs(tau) / EFFORT_IIWA7).max()
    print(f"largest |tau|/effort: {ratio:.6f}")
    assert 0.999 < ratio <= 1.0 + 1e-12


def rock_only(**start):
    return simulate_fmu(fmu_path("arm"), stop_time=0.5, step_size=0.01, output_interval=0.01,
                        start_values={"scene": 2, **start},
                        output=[f"rock.p[{i}]" for i in (1, 2, 3)] + [f"rock.w[{i}]" for i in (1, 2, 3)]
                        + [f"rock.v[{i}]" for i in (1, 2, 3)])


def test_rock_only_free_flight_is_the_closed_form_parabola():
    r = rock_only(**{"rock.p0[1]": 0.2, "rock.p0[3]": 1.0, "rock.v0[1]": 6.0, "rock.v0[2]": -0.5,
                     "rock.v0[3]": 2.0})
    t = r["time"]
    exact = np.stack([0.2 + 6.0 * t, -0.55 - 0.5 * t, 1.0 + 2.0 * t - 0.5 * 9.81 * t**2])
    got = np.stack([r["rock.p[1]"], r["rock.p[2]"], r["rock.p[3]"]])
    err = np.abs(got - exact).max()
    print(f"free flight vs parabola after 0.5 s: {err:.2e} m")
    assert err < 1e-6


def test_rock_only_constant_force_gives_the_closed_form_acceleration():
    # rock.f_ext is an input: a constant 2 N up on a 0.25 kg rock
    signal = np.array([(0.0, 2.0), (1.0, 2.0)], dtype=[("time", float), ("rock.f_ext[3]", float)])
    r = simulate_fmu(fmu_path("arm"), stop_time=0.5, step_size=0.01, output_interval=0.01,
                     start_values={"scene": 2, "rock.p0[3]": 1.0}, input=signal,
                     output=["rock.p[3]", "rock.v[3]"])
    a = 2.0 / 0.25 - 9.81
    t = r["time"]
    assert np.abs(r["rock.v[3]"] - a * t).max() < 1e-12
    assert np.abs(r["rock.p[3]"] - (1.0 + 0.5 * a * t**2)).max() < 1e-12


def test_rock_only_spin_is_preserved_in_flight():
    r = rock_only(**{"rock.p0[3]": 1.0, "rock.w0[3]": 2 * np.pi * 15, "rock.v0[1]": 5.0})
    w = np.stack([r["rock.w[1]"], r["rock.w[2]"], r["rock.w[3]"]])
    assert np.abs(w - w[:, :1]).max() < 1e-9 * np.abs(w).max()


def test_state_save_restore_gives_identical_outputs(captured):
    c = captured("arm").instantiate().init()
    outs = [c.vr[n] for n in Q + ["rock.p[3]", "ee.p[1]", "ee.p[3]"]]
    h = 1e-3
    for i in range(100):
        c.fmu.doStep(i * h, h)
    state = c.fmu.getFMUstate()
    # a moving command so that the state matters
    c.fmu.setReal([c.vr["q_cmd[1]"]], [-1.2])
    first = []
    for i in range(100, 1100):
        c.fmu.doStep(i * h, h)
        first.append(c.fmu.getReal(outs))
    c.fmu.setFMUstate(state)
    c.fmu.setReal([c.vr["q_cmd[1]"]], [-1.2])
    second = []
    for i in range(100, 1100):
        c.fmu.doStep(i * h, h)
        second.append(c.fmu.getReal(outs))
    assert first == second
    assert abs(first[-1][0] - first[0][0]) > 0.1, "the arm moved"
    c.fmu.freeFMUstate(state)


def test_tracks_a_half_hertz_sine_within_five_milliradians_rms():
    """Joint 2 and 4 follow 0.5 Hz sines at 80 % of their velocity limits (fed through fmpy's
    inputs at every 1 ms communication step); RMS error over the last two periods."""
    q0 = np.array([-np.pi / 2, 0.14, 0.0, -1.51, 0.0, 1.49, 0.0])
    vmax = np.array([1.71, 1.71, 1.745, 2.269, 2.443, 3.142, 3.142])
    omega = np.pi
    amp = np.zeros(7)
    amp[[1, 3]] = 0.8 * vmax[[1, 3]] / omega
    t = np.arange(0.0, 4.0001, 0.001)
    cols = [(ti, *(q0 + amp * np.sin(omega * ti)), *(amp * omega * np.cos(omega * ti))) for ti in t]
    names = [f"q_cmd[{i}]" for i in range(1, 8)] + [f"qd_cmd[{i}]" for i in range(1, 8)]
    signal = np.array(cols, dtype=[("time", float)] + [(n, float) for n in names])
    r = simulate_fmu(fmu_path("arm"), stop_time=4.0, step_size=0.001, output_interval=0.001,
                     input=signal, output=Q)
    steady = r["time"] >= 2.0
    rms = []
    for i in (1, 3):
        # the set-point at the time of the sample (the servo saw it, interpolated, one step earlier)
        want = q0[i] + amp[i] * np.sin(omega * r["time"][steady])
        rms.append(np.sqrt(np.mean((r[Q[i]][steady] - want) ** 2)))
    print(f"0.5 Hz sine via fmpy: RMS error joint 2 {rms[0]:.2e} rad, joint 4 {rms[1]:.2e} rad")
    assert max(rms) < 5e-3


def rotate_inverse(q, v):
    """Rotates the vector v by the inverse of the unit quaternion q (w, x, y, z)."""
    qc = q * np.array([1, -1, -1, -1])
    return quat_mul(quat_mul(qc, np.concatenate([[0.0], v])), q)[1:]


def test_grasp_swing_and_release_through_the_fmu():
    """The rock placed between the pads (rock.p0/quat0 from the grasp frame), the gripper
    closed, then shoulder, elbow and wrist swing to 4 m/s and the fingers open at peak speed:
    slip under 5 mm, the rock leaves at the hand's velocity within 3 %."""
    q_start = np.array([0.0, -0.6, 0.0, 0.6, 0.0, -0.8, 0.0])
    start = {f"q0[{i + 1}]": q for i, q in enumerate(q_start)}
    start.update({f"q_cmd[{i + 1}]": q for i, q in enumerate(q_start)})
    ee_names = [f"ee.p[{i}]" for i in (1, 2, 3)] + [f"ee.quat[{i}]" for i in (1, 2, 3, 4)]
    first = simulate_fmu(fmu_path("arm"), stop_time=0.001, step_size=0.001, start_values=start,
                         output=ee_names)
    p_grasp = np.array([first[n][0] for n in ee_names[:3]])
    q_grasp = np.array([first[n][0] for n in ee_names[3:]])
    # rock axis (body z) along the finger motion (grasp x): rotate +90 deg about grasp y
    q_rock = quat_mul(q_grasp, np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0]))
    start.update({f"rock.p0[{i + 1}]": p for i, p in enumerate(p_grasp)})
    start.update({f"rock.quat0[{i + 1}]": q for i, q in enumerate(q_rock)})
    start["gripper.width0"] = 0.017

    vmax = np.array([1.71, 1.71, 1.745, 2.269, 2.443, 3.142, 3.142])
    direction = np.array([0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0])
    peak = 0.92 * vmax * direction
    settle, duration = 0.3, 0.8
    release = settle + duration / 2
    t = np.arange(0.0, settle + duration + 0.0005, 0.001)
    rows = []
    for ti in t:
        s = np.clip((ti - settle) / duration, 0.0, 1.0)
        x = np.pi * s
        integral = duration * (s / 2 - np.sin(2 * x) / (4 * np.pi))
        rows.append((ti, *(q_start + peak * integral), *(peak * np.sin(x) ** 2),
                     0.11 if ti >= release else 0.0))
    names = [f"q_cmd[{i}]" for i in range(1, 8)] + [f"qd_cmd[{i}]" for i in range(1, 8)] + ["gripper.width_cmd"]
    signal = np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])
    rock = [f"rock.p[{i}]" for i in (1, 2, 3)] + [f"rock.v[{i}]" for i in (1, 2, 3)]
    ee_v = [f"ee.v[{i}]" for i in (1, 2, 3)]
    r = simulate_fmu(fmu_path("arm"), stop_time=settle + duration, step_size=0.001,
                     output_interval=0.001, start_values=start, input=signal,
                     output=ee_names + ee_v + rock + ["rock.grasped", "gripper.width"])
    time = r["time"]
    i0 = np.searchsorted(time, settle)
    assert r["rock.grasped"][i0], "the fingers hold the rock after closing"
    assert abs(r["gripper.width"][i0] - 0.015) < 1e-3, "closed on the flat faces"

    def in_grasp(i):
        p = np.array([r[n][i] for n in rock[:3]]) - np.array([r[n][i] for n in ee_names[:3]])
        return rotate_inverse(np.array([r[n][i] for n in ee_names[3:]]), p)

    ir = np.searchsorted(time, release)
    slip = max(np.linalg.norm(in_grasp(i) - in_grasp(i0)) for i in range(i0, ir))
    speed = np.linalg.norm(np.array([r[n][ir - 1] for n in ee_v]))
    hand = np.array([r[n][ir] for n in ee_v])
    free = next(i for i in range(ir, len(time)) if not r["rock.grasped"][i])
    rock_v = np.array([r[n][free + 1] for n in rock[3:]])
    err = np.linalg.norm(rock_v - hand) / np.linalg.norm(hand)
    print(f"through the FMU: grasp speed {speed:.2f} m/s, slip {slip * 1e3:.2f} mm, "
          f"release velocity error {err * 100:.2f} %")
    assert speed >= 4.0
    assert slip < 5e-3
    assert err < 0.03


def test_initialisation_mode_outputs_are_the_initial_state(captured):
    """Masters (libcosim) read outputs before fmi2ExitInitializationMode: they are the state
    the parameters describe, not zeros."""
    a = captured("arm")
    a.instantiate()
    a.fmu.setupExperiment(startTime=0.0)
    a.fmu.enterInitializationMode()
    q0 = [0.1, 0.2, 0.0, -1.0, 0.0, 1.0, 0.3]
    a.fmu.setReal([a.vr[f"q0[{i}]"] for i in range(1, 8)], q0)
    a.fmu.setReal([a.vr["rock.p0[1]"]], [0.05])
    q = a.fmu.getReal([a.vr[f"q[{i}]"] for i in range(1, 8)])
    quat = a.fmu.getReal([a.vr[f"rock.quat[{i}]"] for i in range(1, 5)])
    p = a.fmu.getReal([a.vr["rock.p[1]"]])
    assert np.allclose(q, q0) and np.allclose(quat, [1, 0, 0, 0]) and abs(p[0] - 0.05) < 1e-15
    a.fmu.exitInitializationMode()
    assert np.allclose(a.fmu.getReal([a.vr[f"q[{i}]"] for i in range(1, 8)]), q0, atol=1e-9)


def test_the_torques_are_true_from_the_end_of_initialisation():
    """`tau` once fmi2ExitInitializationMode returns is what the first physics step applies
    (the gravity torque at q0, holding still), not 0: the same as after a first step of 10 us
    within 0.1 % of the largest, and the same as the holding torque after a second."""
    from conftest import Captured

    arm = Captured("arm").instantiate()
    arm.fmu.setupExperiment(startTime=0.0)
    arm.fmu.enterInitializationMode()
    arm.fmu.exitInitializationMode()
    vr = [arm.vr[n] for n in TAU]
    at_start = np.array(arm.fmu.getReal(vr))
    arm.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-5)
    first = np.array(arm.fmu.getReal(vr))
    t = 1e-5
    while t < 1.0:
        arm.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
        t += 1e-3
    held = np.array(arm.fmu.getReal(vr))
    arm.fmu.terminate()
    arm.fmu.freeInstance()
    print(f"tau after initialisation {at_start.round(3)}, after 10 us {first.round(3)}, after 1 s {held.round(3)}")
    scale = np.abs(first).max()
    assert scale > 10.0, "the shoulder holds the arm against gravity"
    assert np.abs(at_start - first).max() < 1e-3 * scale
    assert np.abs(at_start - held).max() < 1e-2 * scale
