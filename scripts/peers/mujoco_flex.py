#!/usr/bin/env python3
"""MuJoCo side of nape-study's peer comparison (docs/study.md, "Peers").

Usage: mujoco_flex.py JOB.json OUT_DIR

JOB.json (written by nape-study) holds a tetrahedral mesh with lumped node masses, a linear
material, the pinned nodes (fixed ones, and ones carried rigidly about an axis through a pivot
along a piecewise-linear angle track), gravity, the simulated duration, the sample times and
what to run: a bisection for the largest stable time step and a list of time steps to time.

The mesh becomes a 3-D MuJoCo flex (MuJoCo 3.17): every node that is not fixed is a body with
three slide joints; a free node's body has the node's lumped mass, a swung node's body is
heavy (HEAVY_MASS) and its position and velocity are prescribed before every step; the fixed
nodes are vertices of a static body. Elasticity young, poisson and damping (= Rayleigh beta);
no joint damping (MuJoCo refuses it on flex vertex bodies, so the job's Rayleigh alpha must be
0); no contacts; the "discrete" integrator with the CG solver, which 3.17 requires for flex
elasticity (the stiffness enters an implicit effective metric M + K solved by CG).

OUT_DIR/result.json lists every run (time step, stable or why not, wall and on-CPU seconds of
mj_step only, steps); the node positions at the sample times of every completed timed run go
to OUT_DIR/<run>.f64 (little-endian float64, samples x nodes x 3, metres). Exit codes: 0 done,
1 unusable job or MuJoCo failed to load the model (message on stderr), 2 wrong usage.
"""

import json
import math
import os
import sys
import time

import numpy as np


def fail(message):
    print(f"mujoco_flex.py: {message}", file=sys.stderr)
    sys.exit(1)


def load_job(path):
    try:
        with open(path, encoding="utf-8") as f:
            job = json.load(f)
    except (OSError, ValueError) as e:
        fail(f"{path}: cannot read the job: {e}")
    need = [
        "nodes", "masses", "tets", "material", "gravity", "fixed", "swung", "pivot", "axis",
        "track_times", "track_angles", "duration", "sample_times", "energy_bound",
        "max_speed", "bisection", "timed_dts",
    ]
    missing = [k for k in need if k not in job]
    if missing:
        fail(f"{path}: missing fields {', '.join(missing)}")
    n = len(job["nodes"])
    if n == 0 or len(job["masses"]) != n:
        fail(f"{path}: {n} nodes but {len(job['masses'])} masses")
    for t in job["tets"]:
        if len(t) != 4 or any(not 0 <= i < n for i in t):
            fail(f"{path}: tetrahedron {t} is not four node indices below {n}")
    if min(job["masses"]) <= 0.0:
        fail(f"{path}: a node mass is not positive")
    if job["material"].get("rayleigh_alpha", 0.0) != 0.0:
        fail(f"{path}: rayleigh_alpha must be 0: MuJoCo refuses joint damping on flex vertex bodies")
    return job


def num(v):
    """A number as MJCF text (numpy scalars print as np.float64(..) with repr)."""
    return f"{float(v):.17g}"


def nums(values):
    return " ".join(num(v) for v in values)


# Mass (kg) of each swung node's body: so large that the muscle's forces do not move it within
# a step; its position and velocity are prescribed before every step. (A body carrying all the
# swung nodes on a hinge is a "general attachment", which MuJoCo 3.17 steps about 5x slower;
# a mocap body is refused by flex elasticity.)
HEAVY_MASS = 1e6


def rotate(axis, angle, v):
    """Rodrigues' rotation of the rows of v (k x 3) about the unit axis."""
    a = np.asarray(axis, dtype=float)
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(a, v) * s + np.outer(v @ a, a) * (1.0 - c)


class Scene:
    """The job's mesh as an MJCF model text, and the bookkeeping of node roles."""

    def __init__(self, job):
        self.job = job
        self.nodes = np.asarray(job["nodes"], dtype=float)
        n = len(self.nodes)
        self.fixed = sorted(set(job["fixed"]))
        self.swung = sorted(set(job["swung"]) - set(self.fixed))
        # Every node that is not fixed is a body with three slide joints, in node order: the
        # free ones with their lumped mass, the swung ones heavy and prescribed.
        fixed = set(self.fixed)
        self.moving = [i for i in range(n) if i not in fixed]
        slot = {node: k for k, node in enumerate(self.moving)}
        self.free_slots = [slot[i] for i in self.moving if i not in set(self.swung)]
        self.swung_slots = [slot[i] for i in self.swung]
        self.pivot = np.asarray(job["pivot"], dtype=float)
        axis = np.asarray(job["axis"], dtype=float)
        self.axis = axis / np.linalg.norm(axis)

    def angle(self, t):
        return float(np.interp(t, self.job["track_times"], self.job["track_angles"]))

    def swung_at(self, t):
        """World positions of the swung nodes at time t."""
        rest = self.nodes[self.swung] - self.pivot
        return self.pivot + rotate(self.axis, self.angle(t), rest)

    def mjcf(self, dt):
        job = self.job
        mat = job["material"]
        swung = set(self.swung)
        lines = [
            '<mujoco model="nape-peer">',
            f'  <option timestep="{num(dt)}" integrator="discrete" solver="CG" '
            f'tolerance="{num(job.get("tolerance", 1e-8))}" iterations="{job.get("iterations", 10000)}" '
            f'gravity="{nums(job["gravity"])}">',
            '    <flag contact="disable"/>',
            "  </option>",
            "  <worldbody>",
            '    <body name="base"/>',
        ]
        for i in self.moving:
            p = self.nodes[i]
            m = HEAVY_MASS if i in swung else job["masses"][i]
            lines.append(f'    <body name="n{i}" pos="{nums(p)}">')
            lines.append(f'      <inertial pos="0 0 0" mass="{num(m)}" diaginertia="{nums((m, m, m))}"/>')
            for ax in ("1 0 0", "0 1 0", "0 0 1"):
                lines.append(f'      <joint type="slide" axis="{ax}"/>')
            lines.append("    </body>")
        lines.append("  </worldbody>")
        fixed = set(self.fixed)
        bodies, vertex = [], []
        for i, p in enumerate(self.nodes):
            if i in fixed:
                bodies.append("base")
                vertex.extend(p)
            else:
                bodies.append(f"n{i}")
                vertex.extend((0.0, 0.0, 0.0))
        elements = " ".join(str(i) for t in job["tets"] for i in t)
        lines += [
            "  <deformable>",
            f'    <flex name="muscle" dim="3" radius="0" body="{" ".join(bodies)}"',
            f'          vertex="{nums(vertex)}"',
            f'          element="{elements}">',
            f'      <elasticity young="{num(mat["youngs_modulus"])}" poisson="{num(mat["poisson_ratio"])}" '
            f'damping="{num(mat["rayleigh_beta"])}"/>',
            '      <contact contype="0" conaffinity="0" selfcollide="none"/>',
            "    </flex>",
            "  </deformable>",
            "</mujoco>",
        ]
        return "\n".join(lines)


def run(mujoco, scene, dt, record):
    """Steps the scene for the job's duration at dt. Returns (outcome dict, samples or None)."""
    job = scene.job
    try:
        model = mujoco.MjModel.from_xml_string(scene.mjcf(dt))
    except ValueError as e:
        fail(f"MuJoCo refused the model at dt = {dt}: {e}")
    data = mujoco.MjData(model)
    rest_moving = scene.nodes[scene.moving]
    masses = np.asarray(job["masses"], dtype=float)[scene.moving][scene.free_slots]
    swung_rest = scene.nodes[scene.swung]
    sw = np.asarray(scene.swung_slots, dtype=int)
    # Enough steps to reach the duration (the last sample time), also for a dt that does
    # not divide it.
    steps = max(1, math.ceil(job["duration"] / dt - 1e-9))
    samples = list(job["sample_times"])
    out = [] if record else None
    n = len(scene.nodes)
    energy_scale = float(np.sum(job["masses"])) * (0.5 + 0.981)

    prev_t, prev_x = 0.0, scene.nodes.copy()
    next_sample = 0
    wall = cpu = 0.0
    max_ratio = 0.0
    reason = ""
    target0 = scene.swung_at(0.0)
    for k in range(steps):
        t1 = (k + 1) * dt
        target1 = scene.swung_at(t1)
        if len(sw):
            q = data.qpos.reshape(-1, 3)
            v = data.qvel.reshape(-1, 3)
            q[sw] = target0 - swung_rest
            v[sw] = (target1 - target0) / dt
        target0 = target1
        w0, c0 = time.perf_counter(), time.thread_time()
        mujoco.mj_step(model, data)
        wall += time.perf_counter() - w0
        cpu += time.thread_time() - c0
        if any(w.number > 0 for w in data.warning):
            reason = f"step {k + 1}: MuJoCo warned (bad acceleration, or the solve did not converge)"
            break
        q = data.qpos.reshape(-1, 3)
        v = data.qvel.reshape(-1, 3)[scene.free_slots]
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            reason = f"step {k + 1}: non-finite state"
            break
        speed = float(np.max(np.linalg.norm(v, axis=1))) if len(v) else 0.0
        if speed > job["max_speed"]:
            reason = f"step {k + 1}: speed {speed:.3g} m/s above {job['max_speed']} m/s"
            break
        kinetic = 0.5 * float(np.sum(masses * np.sum(v * v, axis=1)))
        max_ratio = max(max_ratio, kinetic / energy_scale)
        if max_ratio > job["energy_bound"]:
            reason = f"step {k + 1}: kinetic energy {max_ratio:.3g} energy scales, above the bound"
            break
        if record:
            x = scene.nodes.copy()
            x[scene.moving] = rest_moving + q
            while next_sample < len(samples) and samples[next_sample] <= t1 + 1e-12:
                ts = samples[next_sample]
                w = (ts - prev_t) / (t1 - prev_t)
                out.append(prev_x + w * (x - prev_x))
                next_sample += 1
            prev_t, prev_x = t1, x
    done = k + 1 if not reason else k
    outcome = {
        "dt": dt,
        "stable": not reason,
        "reason": reason,
        "steps": done,
        "steps_planned": steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "max_kinetic_ratio": max_ratio,
    }
    if record and not reason:
        return outcome, np.asarray(out, dtype="<f8").reshape(len(out), n, 3)
    return outcome, None


def main():
    if len(sys.argv) != 3:
        print("usage: mujoco_flex.py JOB.json OUT_DIR", file=sys.stderr)
        sys.exit(2)
    job = load_job(sys.argv[1])
    out_dir = sys.argv[2]
    try:
        import mujoco
    except ImportError as e:
        fail(f"cannot import mujoco (install tests/python/requirements.txt into .venv): {e}")
    os.makedirs(out_dir, exist_ok=True)
    scene = Scene(job)
    result = {
        "engine": "mujoco",
        "version": mujoco.__version__,
        "integrator": "discrete",
        "solver": "CG",
        "free_nodes": len(scene.free_slots),
        "swung_nodes": len(scene.swung_slots),
        "fixed_nodes": len(scene.fixed),
        "dofs": 3 * len(scene.moving),
        "bisection": [],
        "timed": [],
    }
    lo, hi = job["bisection"]["dt_stable"], job["bisection"]["dt_max"]
    probe, _ = run(mujoco, scene, hi, False)
    result["bisection"].append(probe)
    if probe["stable"]:
        lo = hi
    else:
        probe, _ = run(mujoco, scene, lo, False)
        result["bisection"].append(probe)
        if not probe["stable"]:
            lo = None
        else:
            for _ in range(job["bisection"]["iterations"]):
                mid = math.sqrt(lo * hi)
                probe, _ = run(mujoco, scene, mid, False)
                result["bisection"].append(probe)
                if probe["stable"]:
                    lo = mid
                else:
                    hi = mid
    result["largest_stable_dt"] = lo
    dts = list(job["timed_dts"])
    if lo is not None and job["bisection"].get("time_largest", True):
        dts = [lo] + [d for d in dts if d < lo]
    for i, dt in enumerate(dts):
        outcome, samples = run(mujoco, scene, dt, True)
        outcome["name"] = f"mujoco-{i}"
        if samples is not None:
            path = os.path.join(out_dir, f"mujoco-{i}.f64")
            samples.tofile(path)
            outcome["samples"] = os.path.basename(path)
            outcome["sample_count"] = samples.shape[0]
        result["timed"].append(outcome)
    tmp = os.path.join(out_dir, "result.json.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(result, f, indent=1)
    os.replace(tmp, os.path.join(out_dir, "result.json"))


if __name__ == "__main__":
    main()
