"""SUMO reference for the ring tests: the ring of docs/reference/traffic.md §1 in SUMO 1.15 through TraCI, every
vehicle driven by Flow's IDM as Flow drives it (acceleration computed here, applied with
`slowDown(id, max(v + a dt, 0), 1e-3)`, speed mode 25, ballistic update).

usage: sumo_ring.py OUT_DIR LENGTH VEHICLES DT STEPS NOISE SEED
  builds a ring of 4 edges of LENGTH/4 (as Flow's RingNetwork), places VEHICLES cars of 5 m at uniform spacing
  along the real circumference (SUMO adds short junction lanes), all at speed 0, and runs STEPS steps.
  NOISE > 0 adds sqrt(DT) * N(0, NOISE) to each human's acceleration (numpy's generator seeded with SEED).
(The stepping loop's wall-clock time, TraCI calls included, is the last line of meta.txt: `hacesak bench`
uses it.)
writes OUT_DIR/sumo.f64: per step (the initial state first) the distance each car has driven, then its speed
  (little-endian float64, STEPS + 1 rows of 2 * VEHICLES); OUT_DIR/meta.txt: circumference, initial ring
  positions, vehicle-steps on junction lanes."""
import math
import os
import subprocess
import sys

sys.path.append(os.path.join(os.environ.get("SUMO_HOME", "/usr/share/sumo"), "tools"))
import traci  # noqa: E402
import random  # noqa: E402
import struct  # noqa: E402

out, length, n, dt, steps, noise, seed = sys.argv[1:8]
length, n, dt, steps, noise, seed = float(length), int(n), float(dt), int(steps), float(noise), int(seed)
rng = random.Random(seed)
os.makedirs(out, exist_ok=True)
r = length / (2 * math.pi)
nodes = {"bottom": (0, -r), "right": (r, 0), "top": (0, r), "left": (-r, 0)}
edges = [("bottom", "right", -math.pi / 2), ("right", "top", 0), ("top", "left", math.pi / 2),
         ("left", "bottom", math.pi)]
with open(f"{out}/ring.nod.xml", "w") as f:
    f.write("<nodes>\n")
    for k, (x, y) in nodes.items():
        f.write(f'  <node id="{k}" x="{x:.6f}" y="{y:.6f}" type="priority"/>\n')
    f.write("</nodes>\n")
with open(f"{out}/ring.edg.xml", "w") as f:
    f.write("<edges>\n")
    for a, b, t0 in edges:
        pts = " ".join(f"{r * math.cos(t0 + math.pi / 2 * i / 40):.6f},{r * math.sin(t0 + math.pi / 2 * i / 40):.6f}"
                       for i in range(41))
        f.write(f'  <edge id="{a}" from="{a}" to="{b}" numLanes="1" speed="30" length="{length / 4}" shape="{pts}"/>\n')
    f.write("</edges>\n")
subprocess.run(["netconvert", "--node-files", f"{out}/ring.nod.xml", "--edge-files", f"{out}/ring.edg.xml",
                "--output-file", f"{out}/ring.net.xml", "--no-turnarounds", "true", "--junctions.corner-detail", "0",
                "--no-warnings", "true"], check=True, stdout=subprocess.DEVNULL)
route = " ".join(["bottom", "right", "top", "left"] * 200)
with open(f"{out}/ring.rou.xml", "w") as f:
    f.write('<routes>\n  <vType id="human" length="5" minGap="0.5" accel="2.6" decel="4.5" tau="1" sigma="0" '
            'maxSpeed="30" speedFactor="1" speedDev="0" carFollowModel="IDM"/>\n')
    f.write(f'  <route id="loop" edges="{route}"/>\n</routes>\n')

traci.start(["sumo", "-n", f"{out}/ring.net.xml", "-r", f"{out}/ring.rou.xml", "--step-length", str(dt),
             "--step-method.ballistic", "true", "--time-to-teleport", "-1", "--no-step-log", "true",
             "--no-warnings", "true", "--collision.action", "warn"])
order = ["bottom", "right", "top", "left"]
# The real circumference: the four edges and the junction lanes between them.
lanes = [lane for lane in traci.lane.getIDList()]
circumference = sum(traci.lane.getLength(lane) for lane in lanes)
starts, s = {}, 0.0
for e in order:
    starts[e] = s
    s += traci.lane.getLength(f"{e}_0")
    internal = [lane for lane in lanes if lane.startswith(":") and lane.split("_")[0][1:] == order[(order.index(e) + 1) % 4]]
    s += sum(traci.lane.getLength(lane) for lane in internal)
spacing = circumference / n
ids = [f"h{i}" for i in range(n)]
ring_pos = []
for i, vid in enumerate(ids):
    p = 5.0 + i * spacing  # the front bumper (SUMO's position); the first car's back at 0
    e = max((k for k in order if starts[k] <= p), key=lambda k: starts[k])
    pos = min(p - starts[e], traci.lane.getLength(f"{e}_0") - 0.01)
    ring_pos.append(starts[e] + pos)
    # The route starts at this car's edge (the loop, rotated).
    k = order.index(e)
    rot = (order[k:] + order[:k]) * 200
    traci.route.add(f"r{i}", rot)
    traci.vehicle.add(vid, f"r{i}", typeID="human", depart="now", departPos=str(pos), departSpeed="0")
traci.simulationStep()
for vid in ids:
    traci.vehicle.setSpeedMode(vid, 25)
a_idm, b_idm, v0, T, s0, delta, vlen = 1.3, 2.0, 30.0, 1.0, 2.0, 4.0, 5.0
rows = []
odo0 = {vid: traci.vehicle.getDistance(vid) for vid in ids}


def snapshot():
    return [traci.vehicle.getDistance(v) - odo0[v] for v in ids] + [traci.vehicle.getSpeed(v) for v in ids]


rows.append(snapshot())
on_junction = 0
import time  # noqa: E402
t0 = time.perf_counter()
for _ in range(steps):
    cmds = []
    for vid in ids:
        v = traci.vehicle.getSpeed(vid)
        lead = traci.vehicle.getLeader(vid, 2000.0)
        h = max(lead[1] + 0.5, 1e-3)
        vl = traci.vehicle.getSpeed(lead[0])
        s_star = s0 + max(0.0, v * T + v * (v - vl) / (2 * math.sqrt(a_idm * b_idm)))
        a = a_idm * (1 - (v / v0) ** delta - (s_star / h) ** 2)
        if noise > 0:
            a += math.sqrt(dt) * rng.gauss(0.0, noise)
        if traci.vehicle.getLaneID(vid).startswith(":"):
            on_junction += 1
        cmds.append((vid, max(v + a * dt, 0.0)))
    for vid, target in cmds:
        traci.vehicle.slowDown(vid, target, 1e-3)
    traci.simulationStep()
    rows.append(snapshot())
elapsed = time.perf_counter() - t0
collisions = traci.simulation.getCollidingVehiclesNumber()
traci.close()
with open(f"{out}/sumo.f64", "wb") as f:
    for row in rows:
        f.write(struct.pack(f"<{len(row)}d", *row))
with open(f"{out}/meta.txt", "w") as f:
    f.write(f"{circumference!r}\n")
    f.write(" ".join(repr(p) for p in ring_pos) + "\n")
    f.write(f"{on_junction}\n{collisions}\n{elapsed!r}\n")
