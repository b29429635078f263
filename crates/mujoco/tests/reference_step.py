"""Reference stepping for the alignment tests: the Python `mujoco` 3.17.0 package steps a model as hacesak's
MuJoCo environments do, and writes the states.

usage: reference_step.py MODEL.xml DIR FRAME_SKIP JOINTS DRIVEN
  JOINTS, DRIVEN: comma-separated joint names (the state's joints in order; the joint each action drives)
  DIR/init.f64: qpos then qvel of the state's joints (little-endian float64)
  DIR/ctrl.f64: the actions, one row of len(DRIVEN) per action
  writes DIR/python.f64: the state (qpos then qvel of the joints) after the reset and after every action
The reset is hacesak's: mj_resetData, write qpos and qvel, controls zero, one mj_step."""
import sys

import mujoco
import numpy as np

model_path, folder, frame_skip, joints, driven = sys.argv[1:6]
frame_skip = int(frame_skip)
joints, driven = joints.split(","), driven.split(",")
assert mujoco.__version__ == "3.17.0", mujoco.__version__
m = mujoco.MjModel.from_xml_path(model_path)
d = mujoco.MjData(m)
size = {0: (7, 6), 3: (1, 1)}
layout = []
for name in joints:
    j = m.joint(name)
    nq, nv = size[int(m.jnt_type[j.id])]
    layout.append((int(m.jnt_qposadr[j.id]), int(m.jnt_dofadr[j.id]), nq, nv))
acts = []
for name in driven:
    jid = m.joint(name).id
    acts.append(next(a for a in range(m.nu) if m.actuator_trntype[a] == 0 and m.actuator_trnid[a, 0] == jid))
init = np.fromfile(f"{folder}/init.f64", dtype="<f8")
ctrl = np.fromfile(f"{folder}/ctrl.f64", dtype="<f8").reshape(-1, len(driven))


def state():
    q = [d.qpos[a:a + n] for a, _, n, _ in layout]
    v = [d.qvel[a:a + n] for _, a, _, n in layout]
    return np.concatenate(q + v)


mujoco.mj_resetData(m, d)
k = 0
for a, _, n, _ in layout:
    d.qpos[a:a + n] = init[k:k + n]
    k += n
for _, a, _, n in layout:
    d.qvel[a:a + n] = init[k:k + n]
    k += n
mujoco.mj_step(m, d)
out = [state()]
for row in ctrl:
    d.ctrl[acts] = row
    for _ in range(frame_skip):
        mujoco.mj_step(m, d)
    out.append(state())
np.asarray(out, dtype="<f8").tofile(f"{folder}/python.f64")
