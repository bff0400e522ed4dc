"""A synthetic run directory in the output layout `parsph run` writes (issue 5's contract), for the
post-processing tests.

`write_fixture_run(run_dir)` writes run.json, diagnostics.csv, forces.csv, particles/particles_NNNNNN.h5
and vtk/{particles,walls}_NNNNNN.vtu with particles.pvd and walls.pvd. Nothing is simulated: the water
is a made-up bore (reservoir draining behind a lifting gate, a front running down the dry bed, water
deflected over the girder) and the forces are a made-up impact pulse. Only the layout, names, dtypes and
units are meant to be real; once the writer lands this function can be replaced by a short `parsph run`
of a small flume with particle output (the tests only need a run directory).
"""
import json
import math
from pathlib import Path

import numpy as np

GEOMETRY = {"type": "flume", "tank_length": 2.0, "tank_wall_height": 0.5, "water_height": 0.30,
            "flume_length": 4.0, "gate_speed": 1.0, "gate_height": 0.5, "gate_removal_height": 0.6,
            "girder": True, "girder_x": 1.5, "girder_width": 0.10, "girder_depth": 0.03,
            "girder_bottom": 0.05, "span": 0.10}
SPACING = 0.02
OUTPUT_TIMES = (0.0, 0.4, 0.8, 1.2, 1.6)
END_TIME = 1.6
FRONT_SPEED = 1.4  # m/s, the made-up bore's front speed
BODY_NAMES = ["walls", "gate", "girder"]


def resolved_case(name="fixture"):
    """The resolved case as run.json and the HDF5 `case` attribute hold it (every section, defaults in)."""
    return {
        "case": {"name": name, "description": "synthetic post-processing fixture (not a simulation)"},
        "geometry": dict(GEOMETRY),
        "fluid": {"rho0": 1000.0, "gamma": 7.0, "viscosity": 1.0e-3, "gravity": 9.81, "eos_height": 0.0},
        "sph": {"spacing": SPACING, "h_over_dx": 1.0, "alpha": 0.01, "beta": 0.0, "xsph_eps": 0.01,
                "ghost_kappa": 2.0, "wall_layout": "paper", "repulsion_strength": 0.0, "repulsion_n1": 12,
                "repulsion_n2": 4, "initial_pressure": "hydrostatic"},
        "time": {"end_time": END_TIME, "dt": "adaptive", "courant": 0.2, "force_factor": 0.25},
        "parallel": {"rebalance_interval": 100, "cuts": [], "check_interval": 0},
        "output": {"diagnostics_interval": 0.01, "forces_interval": 0.001, "average_window": 0.1,
                   "max_speed": 0.0, "front_min_neighbours": 4, "progress": False},
    }


def wall_segments(t):
    """(start, end, body, velocity) of every wall line at time t: tank, bed, the rising gate, the girder."""
    g = GEOMETRY
    back = -g["tank_length"]
    segs = [((back, g["tank_wall_height"]), (back, 0.0), 0, (0.0, 0.0)),
            ((back, 0.0), (g["flume_length"], 0.0), 0, (0.0, 0.0))]
    lift = g["gate_speed"] * t
    if lift < g["gate_removal_height"]:
        top = min(g["gate_height"] + lift, g["gate_removal_height"])
        segs.append(((0.0, lift), (0.0, top), 1, (0.0, g["gate_speed"])))
    x0, x1 = g["girder_x"], g["girder_x"] + g["girder_width"]
    y0, y1 = g["girder_bottom"], g["girder_bottom"] + g["girder_depth"]
    segs += [((x1, y0), (x0, y0), 2, (0.0, 0.0)), ((x0, y0), (x0, y1), 2, (0.0, 0.0)),
             ((x0, y1), (x1, y1), 2, (0.0, 0.0)), ((x1, y1), (x1, y0), 2, (0.0, 0.0))]
    return segs


def water(t):
    """Positions and velocities of the made-up bore at time t."""
    g = GEOMETRY
    dx = SPACING
    xs = np.arange(-g["tank_length"] + dx, g["flume_length"], dx)
    ys = np.arange(dx, g["tank_wall_height"], dx)
    x, y = (a.ravel() for a in np.meshgrid(xs, ys))
    front = FRONT_SPEED * t
    h_bore = 0.10
    # depth: the reservoir falls from 0.30 m towards the bore's depth at the gate once it opens
    drawdown = min(1.0, t / 0.8)
    depth = np.where(x < 0, g["water_height"] - drawdown * (g["water_height"] - h_bore) * (1 + x / g["tank_length"]),
                     h_bore * np.clip((front - x) / 0.3, 0.0, 1.0) ** 0.5)
    keep = y < depth
    # splash over and around the girder once the front has passed it
    x0, x1 = g["girder_x"], g["girder_x"] + g["girder_width"]
    y0, y1 = g["girder_bottom"], g["girder_bottom"] + g["girder_depth"]
    if front > x0:
        hump = 0.06 * np.exp(-((x - x0) / 0.12) ** 2) * min(1.0, (front - x0) / 0.3)
        keep |= (y < y1 + hump) & (x > x0 - 0.3) & (x < min(front, x1 + 0.3)) & (y < depth + hump + 0.05)
    keep &= ~((x > x0 - dx / 2) & (x < x1 + dx / 2) & (y > y0 - dx / 2) & (y < y1 + dx / 2))
    x, y = x[keep], y[keep]
    u = np.where(x < 0, FRONT_SPEED * drawdown * np.clip(1 + x / g["tank_length"], 0, 1) ** 2, FRONT_SPEED)
    u = u * (1 + 0.3 * np.exp(-((x - front) / 0.2) ** 2)) if t > 0 else np.zeros_like(x)
    v = np.where((x > x0 - 0.3) & (x < x0) & (y > y0 - 0.02), 0.8 * u, 0.0)
    return x, y, u, v


def wall_particles(t):
    pts, bodies = [], []
    for start, end, body, _ in wall_segments(t):
        length = math.dist(start, end)
        n = max(2, int(round(length / SPACING)) + 1)
        s = np.linspace(0.0, 1.0, n)
        pts.append(np.column_stack([start[0] + s * (end[0] - start[0]), start[1] + s * (end[1] - start[1])]))
        bodies.append(np.full(n, body, dtype=np.int16))
    return np.concatenate(pts), np.concatenate(bodies)


def snapshot(t, index):
    """All particle arrays at time t, rows in no particular order (as after a parallel write)."""
    x, y, vx, vy = water(t)
    wall_xy, wall_body = wall_particles(t)
    n_water = len(x)
    rho0, g = 1000.0, 9.81
    rho_w = rho0 * (1 + 1e-3 * np.clip(0.3 - y, 0, None))
    data = {
        "x": np.concatenate([x, wall_xy[:, 0]]), "y": np.concatenate([y, wall_xy[:, 1]]),
        "vx": np.concatenate([vx, np.zeros(len(wall_xy))]), "vy": np.concatenate([vy, np.zeros(len(wall_xy))]),
        "rho": np.concatenate([rho_w, np.full(len(wall_xy), rho0)]),
        "kind": np.concatenate([np.zeros(n_water, np.int8), np.ones(len(wall_xy), np.int8)]),
        "body": np.concatenate([np.full(n_water, -1, np.int16), wall_body]),
        "gid": np.concatenate([np.arange(n_water), 10**6 + np.arange(len(wall_xy))]).astype(np.int64),
    }
    data["p"] = rho0 * g * np.clip(0.3 - data["y"], 0, None) * (data["kind"] == 0)
    data["m"] = np.full(len(data["x"]), rho0 * SPACING**2)
    order = np.random.default_rng(index).permutation(len(data["x"]))
    return {k: v[order] for k, v in data.items()}


def write_particles_h5(path, t, index, case):
    import h5py
    data = snapshot(t, index)
    segs = wall_segments(t)
    with h5py.File(path, "w") as f:
        for name in ("x", "y", "vx", "vy", "rho", "p", "m"):
            f.create_dataset(name, data=data[name].astype(np.float64))
        f.create_dataset("kind", data=data["kind"].astype(np.int8))
        f.create_dataset("body", data=data["body"].astype(np.int16))
        f.create_dataset("gid", data=data["gid"].astype(np.int64))
        f.attrs.update({"time": t, "step": int(round(t / 5e-5)), "output_index": index, "ranks": 1,
                        "parsph_version": "0.1.0", "case": json.dumps(case)})
        walls = f.create_group("walls")
        walls.create_dataset("start", data=np.array([s[0] for s in segs], dtype=np.float64))
        walls.create_dataset("end", data=np.array([s[1] for s in segs], dtype=np.float64))
        walls.create_dataset("body", data=np.array([s[2] for s in segs], dtype=np.int16))
        walls.create_dataset("velocity", data=np.array([s[3] for s in segs], dtype=np.float64))
        walls.attrs["body_names"] = json.dumps(BODY_NAMES)
    return data


def write_vtk(vtk_dir, t, index, data):
    import meshio
    n = len(data["x"])
    points = np.column_stack([data["x"], data["y"], np.zeros(n)])
    velocity = np.column_stack([data["vx"], data["vy"], np.zeros(n)])
    meshio.write(vtk_dir / f"particles_{index:06d}.vtu", meshio.Mesh(
        points, [("vertex", np.arange(n).reshape(-1, 1))],
        point_data={"velocity": velocity, "speed": np.hypot(data["vx"], data["vy"]), "pressure": data["p"],
                    "density": data["rho"], "kind": data["kind"].astype(np.int32), "gid": data["gid"]}))
    segs = wall_segments(t)
    wall_points = np.array([[*p, 0.0] for s in segs for p in s[:2]])
    meshio.write(vtk_dir / f"walls_{index:06d}.vtu", meshio.Mesh(
        wall_points, [("line", np.arange(2 * len(segs)).reshape(-1, 2))],
        cell_data={"body": [np.array([s[2] for s in segs], dtype=np.int32)]}))


def write_pvd(path, name, times):
    rows = "\n".join(f'    <DataSet timestep="{t:.9g}" group="" part="0" file="vtk/{name}_{i:06d}.vtu"/>'
                     for i, t in enumerate(times))
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                    f"{rows}\n  </Collection>\n</VTKFile>\n")


def impact_forces(t, t_arrival):
    """Made-up drag and lift (N/m): a surge peak after arrival decaying to a quasi-steady drag, with noise."""
    s = np.clip(t - t_arrival, 0, None)
    on = t >= t_arrival
    rng = np.random.default_rng(1)
    fx = on * (30.0 * s / 0.05 * np.exp(1 - s / 0.05) + 8.0 * (1 - np.exp(-s / 0.2))) + on * rng.normal(0, 3, len(t))
    fy = on * (-6.0 * np.exp(-s / 0.05) + 12.0 * (1 - np.exp(-s / 0.4))) + on * rng.normal(0, 2, len(t))
    return fx, fy


def write_fixture_run(run_dir, name="fixture", vtk=True):
    """Write a complete synthetic run into `run_dir` (created) and return its Path."""
    run_dir = Path(run_dir)
    (run_dir / "particles").mkdir(parents=True, exist_ok=True)
    case = resolved_case(name)
    g = GEOMETRY
    t_arrival = g["girder_x"] / FRONT_SPEED

    t = np.round(np.arange(0.0, END_TIME + 1e-9, 0.001), 6)
    fx, fy = impact_forces(t, t_arrival)
    mz = 0.01 * fy
    window = 100
    avg = [np.array([a[max(0, i - window + 1): i + 1].mean() for i in range(len(a))]) for a in (fx, fy, mz)]
    header = ("t [s],Fx [N/m],Fy [N/m],Mz [N m/m],Fx_N [N],Fy_N [N],Fx_avg [N/m],Fy_avg [N/m],"
              "Mz_avg [N m/m],Fx_p [N/m],Fy_p [N/m],Mz_p [N m/m]")
    table = np.column_stack([t, fx, fy, mz, fx * g["span"], fy * g["span"], *avg, 0.9 * fx, 0.9 * fy, 0.9 * mz])
    np.savetxt(run_dir / "forces.csv", table, delimiter=",", header=header, comments="", fmt="%.9g")

    td = np.round(np.arange(0.0, END_TIME + 1e-9, 0.01), 6)
    front = np.maximum(FRONT_SPEED * td, -SPACING)
    n_water = len(water(0.0)[0])
    diag = np.column_stack([td, np.round(td / 5e-5), np.full(len(td), 5e-5), np.full(len(td), 600.0),
                            0.5 * 600 * (FRONT_SPEED * np.minimum(1, td / 0.8)) ** 2 * 0.2, 900 - 50 * td,
                            FRONT_SPEED * 1.3 * (td > 0), front, np.full(len(td), n_water), np.zeros(len(td)),
                            np.where(front > g["girder_x"] + 0.1, 40, 0)])
    np.savetxt(run_dir / "diagnostics.csv", diag, delimiter=",", comments="", fmt="%.10g",
               header="t,step,dt,mass,kinetic_energy,potential_energy,max_speed,front_x,n_water,n_lost,n_over_girder")

    if vtk:
        (run_dir / "vtk").mkdir(exist_ok=True)
    for index, time in enumerate(OUTPUT_TIMES):
        data = write_particles_h5(run_dir / "particles" / f"particles_{index:06d}.h5", time, index, case)
        if vtk:
            write_vtk(run_dir / "vtk", time, index, data)
    if vtk:
        write_pvd(run_dir / "particles.pvd", "particles", OUTPUT_TIMES)
        write_pvd(run_dir / "walls.pvd", "walls", OUTPUT_TIMES)

    steps = int(round(END_TIME / 5e-5))
    record = {
        "parsph_version": "0.1.0", "python": "3.11", "numba": "0.0", "numba_threads": 1, "ranks": 2,
        "status": "completed", "case_file": "fixture.toml", "case": case,
        "derived": {"smoothing_length": SPACING, "sound_speed_c0": math.sqrt(200 * 9.81 * 0.3),
                    "tait_B": 200 * 1000 * 9.81 * 0.3 / 7, "repulsion_strength_D": 5 * 9.81 * 0.3,
                    "max_speed_bound": math.sqrt(200 * 9.81 * 0.3)},
        "time": END_TIME, "steps": steps, "force_evaluations": steps + 1,
        "particles": {"water_initial": n_water, "wall_virtual_initial": len(wall_particles(0.0)[0]),
                      "water_lost": 0},
        "wall_seconds_stepping": 12.5, "wall_seconds_total": 13.0,
        "particle_steps_per_second": steps * n_water / 12.5,
    }
    (run_dir / "run.json").write_text(json.dumps(record, indent=2))
    return run_dir


if __name__ == "__main__":
    import sys
    print(write_fixture_run(sys.argv[1] if len(sys.argv) > 1 else "fixture_run"))
