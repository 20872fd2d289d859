"""Writes xp_engine/assets/a1.urdf from the published A1 parameters (shared/reference/a1.md).

Legs are written in the Unitree hardware order FR, FL, RR, RL so that Newton's DFS joint order equals the
order of the real robot's motor array (no reindexing anywhere). Torque limits default to the Extreme Parkour
reference (hip 20, thigh 30, calf 30 N m); pass ``--effort 20 55 55`` for the table's values.

    python tools/make_a1_urdf.py --out xp_engine/assets/a1.urdf
"""

import argparse

# link: mass, com xyz, inertia (ixx iyy izz ixy ixz iyz) per leg, straight from the table
HIP = {
    "FR": (0.696, (-0.003311, -0.000635, 3.1e-05), (0.000469246, 0.00080749, 0.000552929, 9.409e-06, -3.42e-07, 4.66e-07)),
    "FL": (0.696, (-0.003311, 0.000635, 3.1e-05), (0.000469246, 0.00080749, 0.000552929, -9.409e-06, -3.42e-07, -4.66e-07)),
    "RR": (0.696, (0.003311, -0.000635, 3.1e-05), (0.000469246, 0.00080749, 0.000552929, -9.409e-06, 3.42e-07, 4.66e-07)),
    "RL": (0.696, (0.003311, 0.000635, 3.1e-05), (0.000469246, 0.00080749, 0.000552929, 9.409e-06, 3.42e-07, -4.66e-07)),
}
UPPER_R = (1.013, (-0.003237, 0.022327, -0.027326), (0.005529065, 0.005139339, 0.001367788, -4.825e-06, 0.000343869, -2.2448e-05))
UPPER_L = (1.013, (-0.003237, -0.022327, -0.027326), (0.005529065, 0.005139339, 0.001367788, 4.825e-06, 0.000343869, 2.2448e-05))
LOWER = (0.166, (0.006435, 0.0, -0.107388), (0.002997972, 0.003014022, 3.2426e-05, 0.0, -0.000141163, 0.0))
TOE = (0.06, (0.0, 0.0, 0.0), (9.6e-06, 9.6e-06, 9.6e-06, 0.0, 0.0, 0.0))
SMALL = (0.001, (0.0, 0.0, 0.0), (0.0001, 0.0001, 0.0001, 0.0, 0.0, 0.0))
TRUNK = (4.713, (0.012731, 0.002186, 0.000515), (0.01683993, 0.056579028, 0.064713601, 8.3902e-05, 0.000597679, 2.5134e-05))
HIP_XY = {"FR": (0.183, -0.047), "FL": (0.183, 0.047), "RR": (-0.183, -0.047), "RL": (-0.183, 0.047)}
HALF_PI = "1.57079632679"


def _inertial(m, com, inertia):
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return (
        f'    <inertial><origin xyz="{com[0]} {com[1]} {com[2]}" rpy="0 0 0"/><mass value="{m}"/>'
        f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/></inertial>\n'
    )


def _link(name, params, collision):
    return f'  <link name="{name}">\n{_inertial(*params)}    <collision>{collision}</collision>\n  </link>\n'


def _joint(name, kind, parent, child, xyz, axis=None, limit=None):
    s = f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
    s += f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="0 0 0"/>'
    if axis is not None:
        s += f'<axis xyz="{axis}"/>'
    if limit is not None:
        lo, hi, eff, vel = limit
        s += f'<limit lower="{lo}" upper="{hi}" effort="{eff}" velocity="{vel}"/>'
    return s + "</joint>\n"


def make_urdf(effort=(20.0, 30.0, 30.0)) -> str:
    out = ['<?xml version="1.0"?>\n<!-- Unitree A1 for xp_engine, written by tools/make_a1_urdf.py from '
           'shared/reference/a1.md. Primitive collision shapes only. Leg order FR, FL, RR, RL. -->\n'
           '<robot name="a1">\n']
    out.append(_link("trunk", TRUNK, '<origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.267 0.194 0.114"/></geometry>'))
    out.append(_link("imu_link", SMALL, '<origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size=".001 .001 .001"/></geometry>'))
    out.append(_joint("imu_joint", "fixed", "trunk", "imu_link", (0, 0, 0)))
    for leg in ("FR", "FL", "RR", "RL"):
        side = -1.0 if leg[1] == "R" else 1.0
        hx, hy = HIP_XY[leg]
        cyl = f'<origin xyz="0 0 0" rpy="{HALF_PI} 0 0"/><geometry><cylinder length="{{l}}" radius="{{r}}"/></geometry>'
        out.append(_link(f"{leg}_hip", HIP[leg], cyl.format(l=0.04, r=0.046)))
        out.append(_joint(f"{leg}_hip_joint", "revolute", "trunk", f"{leg}_hip", (hx, hy, 0), "1 0 0",
                          (-0.802851455917, 0.802851455917, effort[0], 52.4)))
        out.append(_link(f"{leg}_upper_shoulder", SMALL, cyl.format(l=0.032, r=0.041)))
        out.append(_joint(f"{leg}_hip_fixed", "fixed", f"{leg}_hip", f"{leg}_upper_shoulder", (0, side * 0.081, 0)))
        upper = UPPER_R if side < 0 else UPPER_L
        out.append(_link(f"{leg}_upper", upper,
                         f'<origin xyz="0 0 -0.1" rpy="0 {HALF_PI} 0"/><geometry><box size="0.2 0.0245 0.034"/></geometry>'))
        out.append(_joint(f"{leg}_upper_joint", "revolute", f"{leg}_hip", f"{leg}_upper", (0, side * 0.08505, 0), "0 1 0",
                          (-1.0471975512, 4.18879020479, effort[1], 28.6)))
        out.append(_link(f"{leg}_lower", LOWER,
                         f'<origin xyz="0 0 -0.1" rpy="0 {HALF_PI} 0"/><geometry><box size="0.2 0.016 0.016"/></geometry>'))
        out.append(_joint(f"{leg}_lower_joint", "revolute", f"{leg}_upper", f"{leg}_lower", (0, 0, -0.2), "0 1 0",
                          (-2.69653369433, -0.916297857297, effort[2], 28.6)))
        out.append(_link(f"{leg}_toe", TOE, '<origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry>'))
        out.append(_joint(f"{leg}_toe_fixed", "fixed", f"{leg}_lower", f"{leg}_toe", (0, 0, -0.2)))
    out.append("</robot>\n")
    return "".join(out)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="xp_engine/assets/a1.urdf")
    p.add_argument("--effort", type=float, nargs=3, default=(20.0, 30.0, 30.0), metavar=("HIP", "THIGH", "CALF"))
    a = p.parse_args()
    with open(a.out, "w") as f:
        f.write(make_urdf(tuple(a.effort)))
