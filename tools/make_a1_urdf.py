"""Writes xp_engine/assets/a1.urdf from the published Unitree A1 parameters (legged_gym's A1, trunk 4.713 kg).

Legs are written in the Unitree hardware order FR, FL, RR, RL so that Newton's DFS joint order equals the
order of the real robot's motor array (no reindexing anywhere). Torque limits default to the Extreme Parkour
reference (hip 20, thigh 30, calf 30 N m); pass ``--effort 20 55 55`` for the legged_gym table's values.

Collision set (default ``--collision-set reference``): that of the Extreme Parkour reference's
``legged_gym/resources/robots/a1/urdf/a1.urdf`` (https://github.com/chengxuxin/extreme-parkour): the trunk box
0.38 x 0.194 x 0.114 m centred 0.1 m ahead of the trunk origin (it covers the head), no hip, shoulder or IMU
colliders, thigh and calf boxes, and each foot its own body (a 0.02 m sphere of 0.06 kg on a fixed joint marked
``dont_collapse``; xp_engine keeps it apart through ``SimCfg.foot_link_names``). ``--collision-set table``
writes the legged_gym table's set instead (0.267 m centred trunk box, hip and shoulder cylinders).

    python tools/make_a1_urdf.py --out xp_engine/assets/a1.urdf
"""

import argparse

# link: mass, com xyz, inertia (ixx iyy izz ixy ixz iyz) per leg, as published for legged_gym's A1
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
    shape = "" if collision is None else f"    <collision>{collision}</collision>\n"
    return f'  <link name="{name}">\n{_inertial(*params)}{shape}  </link>\n'


def _joint(name, kind, parent, child, xyz, axis=None, limit=None, keep=False):
    extra = ' dont_collapse="true"' if keep else ""
    s = f'  <joint name="{name}" type="{kind}"{extra}><parent link="{parent}"/><child link="{child}"/>'
    s += f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="0 0 0"/>'
    if axis is not None:
        s += f'<axis xyz="{axis}"/>'
    if limit is not None:
        lo, hi, eff, vel = limit
        s += f'<limit lower="{lo}" upper="{hi}" effort="{eff}" velocity="{vel}"/>'
    return s + "</joint>\n"


REFERENCE_TRUNK_BOX = ((0.1, 0.0, 0.0), (0.38, 0.194, 0.114))
"""Reference trunk collider: centre in the trunk frame [m], size [m]."""
TABLE_TRUNK_BOX = ((0.0, 0.0, 0.0), (0.267, 0.194, 0.114))
COLLISION_SETS = ("reference", "table")


def make_urdf(effort=(20.0, 30.0, 30.0), collision_set: str = "reference") -> str:
    if collision_set not in COLLISION_SETS:
        raise ValueError(f"collision_set must be one of {COLLISION_SETS}, got {collision_set!r}")
    ref = collision_set == "reference"
    out = ['<?xml version="1.0"?>\n<!-- Unitree A1 for xp_engine, written by tools/make_a1_urdf.py '
           f'(collision set "{collision_set}"). Primitive collision shapes only. Leg order FR, FL, RR, RL. -->\n'
           '<robot name="a1">\n']
    (cx, cy, cz), (sx, sy, sz) = REFERENCE_TRUNK_BOX if ref else TABLE_TRUNK_BOX
    out.append(_link("trunk", TRUNK, f'<origin xyz="{cx} {cy} {cz}" rpy="0 0 0"/><geometry><box size="{sx} {sy} {sz}"/></geometry>'))
    out.append(_link("imu_link", SMALL, None if ref else
                     '<origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size=".001 .001 .001"/></geometry>'))
    out.append(_joint("imu_joint", "fixed", "trunk", "imu_link", (0, 0, 0)))
    for leg in ("FR", "FL", "RR", "RL"):
        side = -1.0 if leg[1] == "R" else 1.0
        hx, hy = HIP_XY[leg]
        cyl = f'<origin xyz="0 0 0" rpy="{HALF_PI} 0 0"/><geometry><cylinder length="{{l}}" radius="{{r}}"/></geometry>'
        out.append(_link(f"{leg}_hip", HIP[leg], None if ref else cyl.format(l=0.04, r=0.046)))
        out.append(_joint(f"{leg}_hip_joint", "revolute", "trunk", f"{leg}_hip", (hx, hy, 0), "1 0 0",
                          (-0.802851455917, 0.802851455917, effort[0], 52.4)))
        out.append(_link(f"{leg}_upper_shoulder", SMALL, None if ref else cyl.format(l=0.032, r=0.041)))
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
        out.append(_joint(f"{leg}_toe_fixed", "fixed", f"{leg}_lower", f"{leg}_toe", (0, 0, -0.2), keep=True))
    out.append("</robot>\n")
    return "".join(out)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="xp_engine/assets/a1.urdf")
    p.add_argument("--effort", type=float, nargs=3, default=(20.0, 30.0, 30.0), metavar=("HIP", "THIGH", "CALF"))
    p.add_argument("--collision-set", choices=COLLISION_SETS, default="reference")
    a = p.parse_args()
    with open(a.out, "w") as f:
        f.write(make_urdf(tuple(a.effort), a.collision_set))
