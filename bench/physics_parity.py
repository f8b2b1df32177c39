"""Physics parity: the same H1 edits and torque sequence as
crates/sim/examples/physics_parity.rs, with the Python `mujoco` package.

    pip install mujoco==3.17.0
    python3 bench/physics_parity.py > /tmp/py.txt
    cargo run --release -p drdp-sim --example physics_parity > /tmp/rs.txt
    python3 bench/physics_parity.py --compare /tmp/rs.txt /tmp/py.txt
"""
import math, sys
from pathlib import Path

if len(sys.argv) == 4 and sys.argv[1] == "--compare":
    a = [float(v) for v in open(sys.argv[2]).read().split()]
    b = [float(v) for v in open(sys.argv[3]).read().split()]
    err = max(abs(x - y) for x, y in zip(a, b))
    print(f"max |qpos_rust - qpos_python| over {len(a)} values: {err:.3e}")
    sys.exit(0 if err < 1e-9 else 1)

import mujoco

root = Path(__file__).resolve().parent.parent
spec = mujoco.MjSpec.from_file(str(root / ".deps/unitree_h1/scene.xml"))
spec.option.timestep = 0.005
spec.option.iterations = 100
spec.option.ls_iterations = 50
for act in spec.actuators:
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.biastype = mujoco.mjtBias.mjBIAS_NONE
    act.dyntype = mujoco.mjtDyn.mjDYN_NONE
    act.gainprm = [1.0] + [0.0] * (len(act.gainprm) - 1)
    act.biasprm = [0.0] * len(act.biasprm)
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
spec.discard_visual()
model = spec.compile()
data = mujoco.MjData(model)
default = [0.0, 0.0, -0.267, 0.8, -0.543, 0.0, 0.0, -0.267, 0.8, -0.543, 0.0,
           0.0, 0.2, 0.0, 1.14, 0.0, -0.2, 0.0, 1.14]
data.qpos[2] = 1.0
data.qpos[7:26] = default
for step in range(1000):
    t = step * 0.005
    data.ctrl[:] = [20.0 * math.sin(3.0 * t + j) for j in range(19)]
    mujoco.mj_step(model, data)
print(" ".join(f"{v:.12e}" for v in data.qpos))
