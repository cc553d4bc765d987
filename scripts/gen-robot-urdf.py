#!/usr/bin/env python3
"""Writes the project's own robot URDFs (models/data/*.urdf) from the reference model data
(Drake's iiwa_description and wsg_50_description, see models/data/CREDITS.md).

A developer tool: the generated URDFs are committed; the reference model data is not (it is
Drake's, from the RobotLocomotion `models` repository: a folder holding `iiwa_description/` and
`wsg_50_description/`). Run it again only when the derivation changes:

    .venv/bin/python scripts/gen-robot-urdf.py PATH/TO/MODELS

- iiwa7: from iiwa7_no_collision.sdf. Its links are posed in the model frame at q = 0 and its
  joint axes are expressed in the model frame; a URDF joint origin is the parent-to-child
  transform X_PC = X_WP^-1 X_WC and the axis is expressed in the child frame. Angles the SDF
  rounds (1.5708, 3.14159) are snapped to multiples of pi/2 first.
- iiwa14: from iiwa14_no_collision.urdf (already parent-to-child).
- Both: limits (position, velocity, effort, Drake's acceleration), damping, and the motor data
  (gear ratio, rotor inertia) as Drake-style <transmission> elements; the models crate turns
  them into the joint armature (reflected rotor inertia, gear_ratio^2 * rotor_inertia).
- Collision geometry: capsules along each link (radius/length from the link's extent), used for
  arm-table contacts only (self-contacts are off in the arm FMU).
"""
import sys
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

DRAKE = "{http://drake.mit.edu}"


def rpy_to_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def matrix_to_rpy(m):
    """URDF's fixed-axis roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r))."""
    sp = -m[2, 0]
    if abs(sp) > 1 - 1e-12:
        p = np.copysign(np.pi / 2, sp)
        r = 0.0
        y = np.arctan2(-m[0, 1], m[1, 1])
    else:
        p = np.arcsin(sp)
        r = np.arctan2(m[2, 1], m[2, 2])
        y = np.arctan2(m[1, 0], m[0, 0])
    return np.array([r, p, y])


def snap(angle):
    """The SDF writes pi/2 and pi as 1.5708 and 3.14159; snap such angles to the exact value so
    that joint axes come out exact instead of off by 4e-6."""
    k = round(angle / (np.pi / 2))
    return k * np.pi / 2 if abs(angle - k * np.pi / 2) < 1e-4 else angle


def pose(text):
    v = [float(x) for x in text.split()]
    v[3:6] = [snap(a) for a in v[3:6]]
    t = np.eye(4)
    t[:3, :3] = rpy_to_matrix(*v[3:6])
    t[:3, 3] = v[:3]
    return t


def fmt(v):
    out = []
    for x in v:
        x = 0.0 if abs(x) < 1e-12 else float(x)
        out.append(f"{round(x, 12):.15g}")
    return " ".join(out)


class Joint:
    def __init__(self, name, parent, child, origin, axis, lower, upper, effort, velocity, accel,
                 damping, gear, rotor):
        self.__dict__.update(locals())


class Link:
    def __init__(self, name, mass, com, inertia):
        self.__dict__.update(locals())


def parse_with_drake_ns(path):
    """Parses XML that may use the `drake:` prefix without declaring it."""
    text = pathlib.Path(path).read_text()
    if 'xmlns:drake' not in text:
        text = text.replace("<sdf ", '<sdf xmlns:drake="http://drake.mit.edu" ', 1)
    return ET.fromstring(text)


def read_iiwa7_sdf(path):
    root = parse_with_drake_ns(path)
    model = root.find("model")
    links, x_w = {}, {}
    for link in model.findall("link"):
        name = link.get("name")
        x_w[name] = pose(link.findtext("pose", "0 0 0 0 0 0"))
        inertial = link.find("inertial")
        ip = pose(inertial.findtext("pose", "0 0 0 0 0 0"))
        assert np.allclose(ip[:3, :3], np.eye(3)), "rotated inertial frames not handled"
        i = inertial.find("inertia")
        inertia = [float(i.findtext(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")]
        links[name] = Link(name, float(inertial.findtext("mass")), ip[:3, 3], inertia)
    joints = []
    for j in model.findall("joint"):
        parent, child = j.findtext("parent"), j.findtext("child")
        x_pc = np.linalg.inv(x_w[parent]) @ x_w[child]
        axis_el = j.find("axis/xyz")
        assert axis_el.get("expressed_in") == "__model__"
        axis_w = np.array([float(x) for x in axis_el.text.split()])
        axis_c = x_w[child][:3, :3].T @ axis_w
        lim = j.find("axis/limit")
        joints.append(Joint(
            j.get("name"), parent, child, x_pc, axis_c,
            float(lim.findtext("lower")), float(lim.findtext("upper")),
            float(lim.findtext("effort")), float(lim.findtext("velocity")),
            float(lim.findtext(DRAKE + "acceleration")),
            float(j.findtext("axis/dynamics/damping", "0")),
            float(j.findtext(DRAKE + "gear_ratio")), float(j.findtext(DRAKE + "rotor_inertia"))))
    return links, joints


def read_iiwa14_urdf(path):
    root = parse_with_drake_ns(path)
    links = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        o = inertial.find("origin")
        assert float(o.get("rpy", "0 0 0").split()[0]) == 0
        i = inertial.find("inertia")
        links[link.get("name")] = Link(
            link.get("name"), float(inertial.find("mass").get("value")),
            np.array([float(x) for x in o.get("xyz").split()]),
            [float(i.get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")])
    motors = {}
    for tr in root.findall("transmission"):
        jn = tr.find("joint").get("name")
        act = tr.find("actuator")
        motors[jn] = (float(act.find(DRAKE + "gear_ratio").get("value")),
                      float(act.find(DRAKE + "rotor_inertia").get("value")))
    joints = []
    for j in root.findall("joint"):
        if j.get("type") != "revolute":
            continue
        o = j.find("origin")
        x = np.eye(4)
        x[:3, :3] = rpy_to_matrix(*[float(v) for v in o.get("rpy").split()])
        x[:3, 3] = [float(v) for v in o.get("xyz").split()]
        lim = j.find("limit")
        gear, rotor = motors[j.get("name")]
        joints.append(Joint(
            j.get("name"), j.find("parent").get("link"), j.find("child").get("link"), x,
            np.array([float(v) for v in j.find("axis").get("xyz").split()]),
            float(lim.get("lower")), float(lim.get("upper")), float(lim.get("effort")),
            float(lim.get("velocity")), float(lim.get(DRAKE + "acceleration")),
            float(j.find("dynamics").get("damping")), gear, rotor))
    return links, joints


def capsule_for(link_name, joints):
    """A capsule from the link's origin to its child joint's origin (the link's bone)."""
    child = [j for j in joints if j.parent == link_name]
    if not child:
        return None
    p = child[0].origin[:3, 3]
    length = float(np.linalg.norm(p))
    if length < 1e-6:
        return None
    z = p / length
    # rotation taking +z to the bone direction
    v = np.cross([0, 0, 1], z)
    c = float(np.dot([0, 0, 1], z))
    if np.linalg.norm(v) < 1e-9:
        r = np.eye(3) if c > 0 else rpy_to_matrix(np.pi, 0, 0)
    else:
        k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        r = np.eye(3) + k + k @ k * (1 / (1 + c))
    return p / 2, matrix_to_rpy(r), length


def write_iiwa(name, source, links, joints, out):
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- skipsim's {name} model, generated by scripts/gen-robot-urdf.py from",
        f"     {source} (Drake's iiwa_description; see CREDITS.md).",
        "     Inertias, joint frames, axes and limits are the source's numbers; transmissions",
        "     carry the motor gear ratio and rotor inertia (armature = gear^2 * rotor inertia);",
        "     collision capsules along each link are this project's, for arm-table contacts. -->",
        f'<robot name="{name}" xmlns:drake="http://drake.mit.edu">',
    ]
    radius = {"iiwa_link_0": 0.09, "iiwa_link_1": 0.07, "iiwa_link_2": 0.07, "iiwa_link_3": 0.065,
              "iiwa_link_4": 0.065, "iiwa_link_5": 0.06, "iiwa_link_6": 0.055, "iiwa_link_7": 0.045}
    for ln in [f"iiwa_link_{i}" for i in range(8)]:
        link = links[ln]
        lines.append(f'  <link name="{ln}">')
        lines.append("    <inertial>")
        lines.append(f'      <origin xyz="{fmt(link.com)}" rpy="0 0 0"/>')
        lines.append(f'      <mass value="{link.mass:.12g}"/>')
        ixx, ixy, ixz, iyy, iyz, izz = link.inertia
        lines.append(f'      <inertia ixx="{ixx:.12g}" ixy="{ixy:.12g}" ixz="{ixz:.12g}" '
                     f'iyy="{iyy:.12g}" iyz="{iyz:.12g}" izz="{izz:.12g}"/>')
        lines.append("    </inertial>")
        cap = capsule_for(ln, joints)
        if cap is not None:
            xyz, rpy, length = cap
            lines.append("    <collision>")
            lines.append(f'      <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>')
            lines.append(f'      <geometry><capsule radius="{radius[ln]}" length="{length:.6g}"/></geometry>')
            lines.append("    </collision>")
        lines.append("  </link>")
    for j in joints:
        lines.append(f'  <joint name="{j.name}" type="revolute">')
        lines.append(f'    <parent link="{j.parent}"/>')
        lines.append(f'    <child link="{j.child}"/>')
        lines.append(f'    <origin xyz="{fmt(j.origin[:3, 3])}" rpy="{fmt(matrix_to_rpy(j.origin[:3, :3]))}"/>')
        lines.append(f'    <axis xyz="{fmt(np.round(j.axis, 12))}"/>')
        lines.append(f'    <limit lower="{j.lower:.12g}" upper="{j.upper:.12g}" effort="{j.effort:.12g}" '
                     f'velocity="{j.velocity:.12g}" drake:acceleration="{j.accel:.12g}"/>')
        lines.append(f'    <dynamics damping="{j.damping:.12g}" friction="0"/>')
        lines.append("  </joint>")
    for i, j in enumerate(joints, 1):
        lines += [
            f'  <transmission name="{name}_transmission_{i}">',
            "    <type>transmission_interface/SimpleTransmission</type>",
            f'    <joint name="{j.name}"/>',
            f'    <actuator name="{name}_motor_{i}">',
            f'      <drake:gear_ratio value="{j.gear:.12g}"/>',
            f'      <drake:rotor_inertia value="{j.rotor:.12g}"/>',
            "    </actuator>",
            "  </transmission>",
        ]
    lines.append("</robot>")
    out.write_text("\n".join(lines) + "\n")


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: gen-robot-urdf.py MODELS (the folder with iiwa_description/ and "
                 "wsg_50_description/)")
    ref = pathlib.Path(sys.argv[1])
    out = pathlib.Path(__file__).resolve().parent.parent / "models" / "data"
    out.mkdir(parents=True, exist_ok=True)
    src7 = ref / "iiwa_description/sdf/iiwa7_no_collision.sdf"
    links, joints = read_iiwa7_sdf(src7)
    write_iiwa("iiwa7", "iiwa_description/sdf/iiwa7_no_collision.sdf", links, joints, out / "iiwa7.urdf")
    src14 = ref / "iiwa_description/urdf/iiwa14_no_collision.urdf"
    links, joints = read_iiwa14_urdf(src14)
    write_iiwa("iiwa14", "iiwa_description/urdf/iiwa14_no_collision.urdf", links, joints, out / "iiwa14.urdf")
    print(f"wrote {out / 'iiwa7.urdf'} and {out / 'iiwa14.urdf'}")


if __name__ == "__main__":
    main()
