"""The arm FMU as a whole, driven by fmpy (issue 3's acceptance, the parts that have landed)."""
import numpy as np
from fmpy import simulate_fmu

from conftest import fmu_path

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
