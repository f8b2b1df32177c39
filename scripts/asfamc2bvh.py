#!/usr/bin/env python3
"""CMU ASF/AMC motion capture to BVH, for the real-clip test set (models/mocap/).

    scripts/asfamc2bvh.py SUBJECT.asf TRIAL.amc OUT.bvh [--units inch|cm|asf] [--order ZYX|YXZ]
        [--every N] [--frames A:B] [--names asf|leftupleg]

Each ASF bone becomes a BVH joint placed at the bone's start, so the joint named `lfemur` is
the hip, `ltibia` the knee, `lfoot` the ankle (the naming of BVH files converted straight from
ASF/AMC); `--names leftupleg` renames the leg and arm joints to the LeftUpLeg / LeftLeg /
LeftFoot / LeftArm scheme. Rotations are exact: a joint's BVH local rotation is its parent's
world rotation inverted times its own (ASF: W = W_parent · C · M · C⁻¹), written as Euler
angles in the chosen channel order and checked by recomposition. Needs only Python 3.

The CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu) is free for any use.
"""
import argparse
import math
import sys


def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def transpose(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


def mat_vec(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def rot(axis, deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    if axis == "x":
        return [[1, 0, 0], [0, c, -s], [0, s, c]]
    if axis == "y":
        return [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def euler_xyz(rx, ry, rz):
    """Rotation about x, then y, then z (fixed axes): Rz · Ry · Rx, as ASF `axis ... XYZ`."""
    return mat_mul(rot("z", rz), mat_mul(rot("y", ry), rot("x", rx)))


def to_euler(r, order):
    """Angles (deg) with R = R_a(α) · R_b(β) · R_c(γ) for the channel order a b c."""
    d = math.degrees
    if order == "ZYX":
        b = math.asin(max(-1.0, min(1.0, -r[2][0])))
        a = math.atan2(r[1][0], r[0][0])
        c = math.atan2(r[2][1], r[2][2])
    elif order == "YXZ":
        b = math.asin(max(-1.0, min(1.0, -r[1][2])))
        a = math.atan2(r[0][2], r[2][2])
        c = math.atan2(r[1][0], r[1][1])
    else:
        raise SystemExit(f"--order {order}: use ZYX or YXZ")
    ang = [d(a), d(b), d(c)]
    # Recompose and check (a gimbal-lock frame would fail here, loudly).
    m = mat_mul(rot(order[0].lower(), ang[0]), mat_mul(rot(order[1].lower(), ang[1]), rot(order[2].lower(), ang[2])))
    err = max(abs(m[i][j] - r[i][j]) for i in range(3) for j in range(3))
    if err > 1e-6:
        raise SystemExit(f"Euler decomposition failed (error {err:.2e})")
    return ang


def parse_asf(path):
    text = open(path).read().splitlines()
    bones = {"root": {"name": "root", "dir": [0, 0, 0], "length": 0.0, "axis": [0, 0, 0], "dof": ["rx", "ry", "rz"]}}
    length_unit = 1.0
    hierarchy = {}
    section = None
    cur = None
    for line in text:
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if s.startswith(":"):
            section = s.split()[0]
            if section == ":root":
                cur = bones["root"]
            continue
        w = s.split()
        if section == ":units" and w[0] == "length":
            length_unit = float(w[1])
        elif section == ":root":
            if w[0] == "axis":
                pass
            elif w[0] == "orientation":
                cur["axis"] = [float(x) for x in w[1:4]]
        elif section == ":bonedata":
            if w[0] == "begin":
                cur = {"dof": [], "axis": [0, 0, 0]}
            elif w[0] == "end":
                bones[cur["name"]] = cur
            elif w[0] == "name":
                cur["name"] = w[1]
            elif w[0] == "direction":
                cur["dir"] = [float(x) for x in w[1:4]]
            elif w[0] == "length":
                cur["length"] = float(w[1])
            elif w[0] == "axis":
                if w[4] != "XYZ":
                    raise SystemExit(f"{path}: axis order {w[4]} not supported (CMU uses XYZ)")
                cur["axis"] = [float(x) for x in w[1:4]]
            elif w[0] == "dof":
                cur["dof"] = w[1:]
        elif section == ":hierarchy":
            if w[0] in ("begin", "end"):
                continue
            hierarchy.setdefault(w[0], []).extend(w[1:])
    for b in bones.values():
        b["C"] = euler_xyz(*b["axis"])
        b["Cinv"] = transpose(b["C"])
    return bones, hierarchy, length_unit


def parse_amc(path):
    frames, cur = [], None
    for line in open(path):
        s = line.strip()
        if not s or s.startswith("#") or s.startswith(":"):
            continue
        w = s.split()
        if len(w) == 1 and w[0].isdigit():
            cur = {}
            frames.append(cur)
        else:
            cur[w[0]] = [float(x) for x in w[1:]]
    return frames


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("asf")
    ap.add_argument("amc")
    ap.add_argument("out")
    ap.add_argument("--units", default="inch", choices=["inch", "cm", "asf"])
    ap.add_argument("--order", default="ZYX", choices=["ZYX", "YXZ"])
    ap.add_argument("--every", type=int, default=1, help="keep every Nth frame (CMU records 120 Hz)")
    ap.add_argument("--frames", default=None, help="A:B, a frame range of the AMC (before --every)")
    ap.add_argument("--names", default="asf", choices=["asf", "leftupleg"])
    a = ap.parse_args()

    bones, hier, unit = parse_asf(a.asf)
    frames = parse_amc(a.amc)
    if a.frames:
        lo, hi = (int(x) for x in a.frames.split(":"))
        frames = frames[lo:hi]
    frames = frames[:: a.every]
    # ASF lengths are in units of (inches / length); BVH offsets in the chosen unit.
    scale = {"inch": 1.0 / unit, "cm": 2.54 / unit, "asf": 1.0}[a.units]
    rename = {}
    if a.names == "leftupleg":
        for side, S in (("l", "Left"), ("r", "Right")):
            rename.update({
                f"{side}femur": f"{S}UpLeg", f"{side}tibia": f"{S}Leg", f"{side}foot": f"{S}Foot",
                f"{side}toes": f"{S}ToeBase", f"{side}humerus": f"{S}Arm", f"{side}radius": f"{S}ForeArm",
                f"{side}wrist": f"{S}Hand",
            })
        rename["root"] = "Hips"
    name = lambda b: rename.get(b, b)

    parent = {c: p for p, cs in hier.items() for c in cs}
    order_list = []

    def walk(b):
        order_list.append(b)
        for c in hier.get(b, []):
            walk(c)

    walk("root")
    ch = {"ZYX": "Zrotation Yrotation Xrotation", "YXZ": "Yrotation Xrotation Zrotation"}[a.order]
    lines = ["HIERARCHY"]

    def emit(b, depth):
        ind = "\t" * depth
        if b == "root":
            lines.append(f"ROOT {name(b)}")
            lines.append("{")
            lines.append("\tOFFSET 0.0 0.0 0.0")
            lines.append(f"\tCHANNELS 6 Xposition Yposition Zposition {ch}")
        else:
            p = bones[parent[b]]
            off = [x * p["length"] * scale for x in p["dir"]]
            lines.append(f"{ind}JOINT {name(b)}")
            lines.append(f"{ind}{{")
            lines.append(f"{ind}\tOFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
            lines.append(f"{ind}\tCHANNELS 3 {ch}")
        kids = hier.get(b, [])
        if not kids:
            me = bones[b]
            off = [x * me["length"] * scale for x in me["dir"]]
            lines.append(f"{ind}\tEnd Site")
            lines.append(f"{ind}\t{{")
            lines.append(f"{ind}\t\tOFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
            lines.append(f"{ind}\t}}")
        for c in kids:
            emit(c, depth + 1)
        lines.append(f"{ind}}}")

    emit("root", 0)
    lines.append("MOTION")
    lines.append(f"Frames: {len(frames)}")
    lines.append(f"Frame Time: {a.every / 120.0:.7f}")
    for fr in frames:
        world = {}
        vals = []
        for b in order_list:
            bone = bones[b]
            m = fr.get(b, [])
            if b == "root":
                pos = [x * scale for x in m[:3]]
                rx, ry, rz = m[3:6]
                w = mat_mul(bone["C"], mat_mul(euler_xyz(rx, ry, rz), bone["Cinv"]))
                world[b] = w
                local = w
                vals += pos
            else:
                r = {"rx": 0.0, "ry": 0.0, "rz": 0.0}
                for d, v in zip(bone["dof"], m):
                    r[d] = v
                M = euler_xyz(r["rx"], r["ry"], r["rz"])
                wp = world[parent[b]]
                w = mat_mul(wp, mat_mul(bone["C"], mat_mul(M, bone["Cinv"])))
                world[b] = w
                local = mat_mul(transpose(wp), w)
            vals += to_euler(local, a.order)
        lines.append(" ".join(f"{v:.4f}" for v in vals))
    with open(a.out, "w") as f:
        f.write("\n".join(lines) + "\n")
    print(f"{a.out}: {len(frames)} frames at {120.0 / a.every:g} Hz, {len(order_list)} joints, units {a.units}, order {a.order}, names {a.names}", file=sys.stderr)


if __name__ == "__main__":
    main()
