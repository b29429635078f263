"""SUMO reference for the highway test: the highway of docs/reference/traffic.md §2 in SUMO 1.15 through TraCI.

usage: sumo_highway.py OUT_DIR INFLOW END_SPEED STEPS NOISE SEED
  One lane: highway_0 and highway_1 (1 250 m each, 30 m/s) then the ghost edge highway_end (300 m at END_SPEED).
  Two flows enter at the start as Flow defines them (humans int(INFLOW * 21/22), AVs int(INFLOW / 22) vehicles per
  hour, departSpeed 24.1, departPos base, departLane free); SUMO decides when an insertion is safe. Every vehicle
  (AVs too: this is all-human driving) is driven by Flow's IDM (a 1.3, b 2, v0 30, T 1, s0 2, delta 4) with
  NOISE * sqrt(dt) * N(0, 1) added (Python's generator seeded with SEED), then Flow's failsafes
  (obey_speed_limit, safe_velocity, feasible_accel [-4.5, 2.6]), applied with slowDown(id, max(v + a dt, 0), 1e-3)
  under speed mode 12, dt 0.4, ballistic update. Gaps and positions come from each vehicle's distance along the
  route (lane position plus the lengths before its lane), so they match the native simulation's coordinate.
writes OUT_DIR/stats.csv: per step, the mean speed and the speed standard deviation of the vehicles whose front is
  in [500, 2300] m, their number, the vehicles on the road, and the vehicles that have left it.
"""
import math
import os
import random
import subprocess
import sys

sys.path.append(os.path.join(os.environ.get("SUMO_HOME", "/usr/share/sumo"), "tools"))
import traci  # noqa: E402

out, inflow, end_speed, steps, noise, seed = sys.argv[1:7]
inflow, end_speed, steps, noise, seed = float(inflow), float(end_speed), int(steps), float(noise), int(seed)
dt = 0.4
rng = random.Random(seed)
os.makedirs(out, exist_ok=True)
with open(f"{out}/hw.nod.xml", "w") as f:
    f.write("<nodes>\n")
    for i, x in enumerate([0, 1250, 2500, 2800]):
        f.write(f'  <node id="n{i}" x="{x}" y="0" type="priority"/>\n')
    f.write("</nodes>\n")
with open(f"{out}/hw.edg.xml", "w") as f:
    f.write("<edges>\n")
    for i, (eid, speed) in enumerate([("highway_0", 30), ("highway_1", 30), ("highway_end", end_speed)]):
        f.write(f'  <edge id="{eid}" from="n{i}" to="n{i + 1}" numLanes="1" speed="{speed}"/>\n')
    f.write("</edges>\n")
subprocess.run(["netconvert", "--node-files", f"{out}/hw.nod.xml", "--edge-files", f"{out}/hw.edg.xml",
                "--output-file", f"{out}/hw.net.xml", "--no-turnarounds", "true", "--no-warnings", "true"],
               check=True, stdout=subprocess.DEVNULL)
humans, avs = int(inflow * (1 - 1 / 22)), int(inflow / 22)
with open(f"{out}/hw.rou.xml", "w") as f:
    f.write("<routes>\n")
    for t in ["human", "av"]:
        f.write(f'  <vType id="{t}" length="5" minGap="0.5" accel="2.6" decel="4.5" tau="1" sigma="0" maxSpeed="30" '
                'speedFactor="1" speedDev="0" carFollowModel="IDM"/>\n')
    f.write('  <route id="hw" edges="highway_0 highway_1 highway_end"/>\n')
    for t, q in [("human", humans), ("av", avs)]:
        if q > 0:
            f.write(f'  <flow id="{t}" type="{t}" route="hw" begin="0" end="1e9" vehsPerHour="{q}" '
                    'departSpeed="24.1" departPos="base" departLane="free"/>\n')
    f.write("</routes>\n")

traci.start(["sumo", "-n", f"{out}/hw.net.xml", "-r", f"{out}/hw.rou.xml", "--step-length", str(dt),
             "--step-method.ballistic", "true", "--time-to-teleport", "-1", "--no-step-log", "true",
             "--no-warnings", "true", "--collision.action", "warn"])
# Where each lane starts along the route.
offset, s = {}, 0.0
for eid in ["highway_0", "highway_1", "highway_end"]:
    offset[f"{eid}_0"] = s
    s += traci.lane.getLength(f"{eid}_0")
    for lane in traci.lane.getIDList():
        if lane.startswith(":") and eid != "highway_end" and lane.split("_")[0][1:] == f"n{1 + ['highway_0', 'highway_1'].index(eid)}":
            offset[lane] = s
            s += traci.lane.getLength(lane)
a_idm, b_idm, v0, T, s0, delta, vlen = 1.3, 2.0, 30.0, 1.0, 2.0, 4.0, 5.0
exited = 0
rows = []
known = set()
for step in range(steps):
    ids = traci.vehicle.getIDList()
    for vid in ids:
        if vid not in known:
            traci.vehicle.setSpeedMode(vid, 12)
            known.add(vid)
    state = []
    for vid in ids:
        lane = traci.vehicle.getLaneID(vid)
        state.append((offset[lane] + traci.vehicle.getLanePosition(vid), traci.vehicle.getSpeed(vid), vid))
    state.sort(reverse=True)
    cmds = []
    for k, (x, v, vid) in enumerate(state):
        if k == 0:
            vl, h = v, 1e9
        else:
            vl, h = state[k - 1][1], state[k - 1][0] - x - vlen
        hh = max(h, 1e-3)
        s_star = s0 + max(0.0, v * T + v * (v - vl) / (2 * math.sqrt(a_idm * b_idm)))
        a = a_idm * (1 - (v / v0) ** delta - (s_star / hh) ** 2)
        if noise > 0:
            a += math.sqrt(dt) * rng.gauss(0.0, noise)
        limit = 30.0 if x < 2500 else end_speed
        if v + a * dt > limit:
            a = (limit - v) / dt
        if k > 0:
            v_safe = 2 * h / dt + vl - v
            if v + a * dt > v_safe:
                a = (v_safe - v) / dt if v_safe > 0 else -v / dt
        a = min(max(a, -4.5), 2.6)
        cmds.append((vid, max(v + a * dt, 0.0)))
    for vid, target in cmds:
        traci.vehicle.slowDown(vid, target, 1e-3)
    traci.simulationStep()
    exited += traci.simulation.getArrivedNumber()
    speeds, n = [], 0
    for vid in traci.vehicle.getIDList():
        x = offset[traci.vehicle.getLaneID(vid)] + traci.vehicle.getLanePosition(vid)
        n += 1
        if 500 <= x <= 2300:
            speeds.append(traci.vehicle.getSpeed(vid))
    m = sum(speeds) / len(speeds) if speeds else 0.0
    sd = math.sqrt(max(sum(v * v for v in speeds) / len(speeds) - m * m, 0.0)) if speeds else 0.0
    rows.append(f"{m!r},{sd!r},{len(speeds)},{n},{exited}")
collisions = traci.simulation.getCollidingVehiclesNumber()
traci.close()
with open(f"{out}/stats.csv", "w") as f:
    f.write("\n".join(rows) + "\n")
with open(f"{out}/meta.txt", "w") as f:
    f.write(f"{collisions}\n")
