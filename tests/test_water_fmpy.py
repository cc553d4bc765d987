"""fmpy drives the water FMU with a scripted rock trajectory through the surface; the outputs
must equal forces computed here, independently, from the formulas in docs/design.md (numpy), within
1e-9 relative. The segment area and centroid use the central-angle forms
A = r^2 (theta - sin theta) / 2 and ybar = 4 r sin^3(theta/2) / (3 (theta - sin theta)), not
the chord-distance forms of the Rust code."""
import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import fmu_path, quat_mul

RADIUS, THICK, RHO, SURFACE = 0.04, 0.012, 1000.0, 0.02
PARAMS = {"C_D": 0.5, "D": 0.15, "nagahiro.C_D": 1.4, "bocquet.C_L": 0.9, "bocquet.C_f": 0.03,
          "rosellini.C_p": 1.1, "rosellini.nu": 1.2e-6, "rosellini.pile_up": 1.4}
INPUTS = [f"rock.p[{i}]" for i in (1, 2, 3)] + [f"rock.quat[{i}]" for i in (1, 2, 3, 4)] + [
    f"rock.v[{i}]" for i in (1, 2, 3)
] + [f"rock.w[{i}]" for i in (1, 2, 3)]
OUTPUTS = ["rock.f[1]", "rock.f[2]", "rock.f[3]", "rock.tau[1]", "rock.tau[2]", "rock.tau[3]",
           "wetted_area", "depth", "impact_angle", "attack_angle", "contact"]


def axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def trajectory():
    """A rock heading 30 deg left of +x, banked and pitching, diving through the surface
    and back out (time, inputs) sampled every 2 ms."""
    t = np.linspace(0.0, 0.25, 126)
    heading = np.radians(30.0)
    d = np.array([np.cos(heading), np.sin(heading), 0.0])
    rows = []
    for ti in t:
        height = SURFACE + 0.04 - 1.2 * ti + 6.0 * ti**2  # lowest at t = 0.1 s, 2 cm under
        p = 3.0 * ti * d + np.array([0, 0, height])
        v = 3.0 * d + np.array([0, 0, -1.2 + 12.0 * ti])
        w = np.array([0.0, 0.0, 60.0])
        pitch = 0.35 + 0.3 * np.sin(12 * ti)
        bank = 0.15 * np.cos(9 * ti)
        q = quat_mul(axis_angle([0, 0, 1], heading),
                     quat_mul(axis_angle([0, 1, 0], -pitch), axis_angle([1, 0, 0], bank)))
        if ti > 0.15:
            q = -q  # the same rotation, other sign: must not matter
        rows.append((ti, *p, *q, *v, *w))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in INPUTS])


def rotation(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2*(y*y + z*z), 2*(x*y - w*z), 2*(x*z + w*y)],
                     [2*(x*y + w*z), 1 - 2*(x*x + z*z), 2*(y*z - w*x)],
                     [2*(x*z - w*y), 2*(y*z + w*x), 1 - 2*(x*x + y*y)]])


def segment(sagitta, face, up):
    """Area and centroid of the lower face's segment of this sagitta (central-angle forms)."""
    if sagitta <= 0:
        return 0.0, face - RADIUS * up
    if sagitta >= 2 * RADIUS:
        return np.pi * RADIUS**2, face
    theta = 2 * np.arccos((RADIUS - sagitta) / RADIUS)
    area = RADIUS**2 * (theta - np.sin(theta)) / 2
    ybar = 4 * RADIUS * np.sin(theta / 2)**3 / (3 * (theta - np.sin(theta)))
    return area, face - ybar * up


def reference(p, q, v, w, model, point):
    axis = rotation(q)[:, 2]
    n = axis if axis[2] >= 0 else -axis
    face = p - 0.5 * THICK * n
    ez = np.array([0.0, 0.0, 1.0])
    g = ez - n[2] * n
    sin_tilt = np.linalg.norm(g)
    up = g / sin_tilt
    lowest = face - RADIUS * up
    depth = SURFACE - lowest[2]
    sagitta = depth / sin_tilt
    area, centroid = segment(sagitta, face, up)
    at = centroid
    speed = np.linalg.norm(v)
    vn = v @ n
    f = np.zeros(3)
    if area > 0:
        if model == 1:  # seed: rho C_D S |V|^2 max(0, -Vhat.n) n - D V
            f = RHO * PARAMS["C_D"] * area * speed**2 * max(0.0, -vn / speed) * n - PARAMS["D"] * v
        elif model == 2:  # nagahiro: 1/2 C_D rho S (V.n)^2 n while V.n < 0
            f = 0.5 * PARAMS["nagahiro.C_D"] * RHO * area * vn**2 * n if vn < 0 else np.zeros(3)
        elif model == 3:  # bocquet: 1/2 rho |V|^2 S (C_L n - C_f t)
            tang = v - vn * n
            tang = tang / np.linalg.norm(tang)
            f = 0.5 * RHO * speed**2 * area * (PARAMS["bocquet.C_L"] * n - PARAMS["bocquet.C_f"] * tang)
        else:  # rosellini: on the segment the risen water wets, at its centroid
            grown, at = segment(PARAMS["rosellini.pile_up"] * sagitta, face, up)
            v_cp = v + np.cross(w, at - p)
            push = max(0.0, -(v_cp @ n))
            tang = v - vn * n
            re = max(speed * 2 * RADIUS / PARAMS["rosellini.nu"], 1e4)
            c_f = 0.075 / (np.log10(re) - 2) ** 2  # ITTC-1957
            f = (0.5 * PARAMS["rosellini.C_p"] * RHO * grown * speed * push * n
                 - 0.5 * c_f * RHO * grown * np.linalg.norm(tang) * tang)
    tau = np.cross(at - p, f) if point == 2 else np.zeros(3)
    vh = np.array([v[0], v[1], 0.0])
    impact = np.arctan2(-v[2], np.linalg.norm(vh))
    attack = np.arcsin(-(n @ (vh / np.linalg.norm(vh))))
    return np.concatenate([f, tau, [area, depth, impact, attack, area > 0]])


@pytest.mark.parametrize("model", [1, 2, 3, 4], ids=["seed", "nagahiro", "bocquet", "rosellini"])
@pytest.mark.parametrize("point", [1, 2], ids=["com", "centroid"])
def test_forces_match_the_formulas(model, point):
    signal = trajectory()
    result = simulate_fmu(
        fmu_path("water"),
        stop_time=0.25,
        step_size=1e-3,
        output_interval=1e-3,
        input=signal,
        output=INPUTS + OUTPUTS,
        start_values={"model": model, "force_point": point, "rho": RHO, "surface_z": SURFACE,
                      "rock.radius": RADIUS, "rock.thickness": THICK, **PARAMS},
    )
    got = np.array([[row[name] for name in OUTPUTS] for row in result], dtype=float)
    want = np.array([reference(np.array([row[f"rock.p[{i}]"] for i in (1, 2, 3)]),
                               np.array([row[f"rock.quat[{i}]"] for i in (1, 2, 3, 4)]),
                               np.array([row[f"rock.v[{i}]"] for i in (1, 2, 3)]),
                               np.array([row[f"rock.w[{i}]"] for i in (1, 2, 3)]), model, point)
                     for row in result])
    wet = want[:, 6] > 0
    assert wet.sum() > 50 and (~wet).sum() > 20, "the path must enter and leave the water"
    assert (got[:, 10] == want[:, 10]).all(), "contact flag"
    # relative 1e-9, with an absolute floor of 1e-9 of the largest magnitude of the same
    # quantity (a vector's components share one: a component that is zero by symmetry is
    # rounding noise)
    scale = np.abs(want).max(axis=0)
    scale[0:3] = scale[0:3].max()
    scale[3:6] = scale[3:6].max()
    err = np.abs(got - want)
    bad = err > 1e-9 * np.maximum(np.abs(want), scale)
    assert not bad.any(), (
        f"columns {[OUTPUTS[j] for j in np.where(bad.any(axis=0))[0]]}, "
        f"max rel err {(err / np.maximum(np.abs(want), scale + 1e-300)).max():.3g}")
    if point == 1:
        assert np.all(got[:, 3:6] == 0.0)
    else:
        assert np.abs(got[wet, 3:6]).max() > 0


def test_skips_are_counted_from_the_inputs():
    """Two dips separated by flights with a 5 mm apex give two skips, then a long contact
    sinks the rock."""
    t = np.arange(0.0, 1.2, 0.001)
    z = np.full_like(t, 0.02)
    z[(t > 0.1) & (t < 0.15)] = 0.0   # dip 1
    z[(t > 0.3) & (t < 0.35)] = 0.0   # dip 2
    z[t > 0.5] = 0.0                  # stays in contact: sinks 0.5 s later
    signal = np.array([(ti, zi) for ti, zi in zip(t, z)], dtype=[("time", float), ("rock.p[3]", float)])
    r = simulate_fmu(fmu_path("water"), stop_time=1.15, step_size=1e-3, output_interval=1e-3,
                     input=signal, output=["skips", "sunk", "contact"])
    skips = r["skips"]
    assert skips[r["time"] < 0.1].max() == 0
    assert skips[(r["time"] > 0.16) & (r["time"] < 0.3)].min() == 1
    assert skips[r["time"] > 0.36].min() == 2 and skips.max() == 2
    sunk_at = r["time"][np.argmax(r["sunk"])]
    assert r["sunk"].any() and 0.99 < sunk_at < 1.02, sunk_at
