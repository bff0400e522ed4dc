"""PySPH 1.0b2 speed anchor: particle-steps per second of PySPH's WCSPH dam_break_2d example.

Run with the PySPH venv's python (run_scripts/pysph_anchor.sh sets it up). For each particle
spacing it does one untimed warm-up run (compiles and caches the generated extension), then
--repeats timed runs, each in a fresh process, serial and with --openmp (OMP_NUM_THREADS=2),
and prints the median. A particle-step is one integrator step of one particle, fluid and
boundary both counted; the example's PECIntegrator does one force evaluation per step.

The stepping is timed from the first pre-step callback (after PySPH's initial acceleration)
to the return of Solver.solve, over a fixed --steps (the example's tf is never reached).
The example takes the particles' h and m from its module-level dx whatever --dx says, so
the child process sets those globals from --dx (h = hdx * dx, hdx = 1.3, m = dx**2 * rho0).

  python pysph_anchor.py [--dx 0.015 0.0113 0.01] [--steps 200] [--repeats 3] [--modes serial omp]
  python pysph_anchor.py --child --dx 0.0113 --steps 200 [--openmp]   # one run, prints JSON
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HDX = 1.3


def child(args):
    """One run in this process: set up the example, step, print a JSON line."""
    import pysph.examples.dam_break_2d as db

    dx = args.dx[0]
    db.dx = dx
    db.hdx = HDX
    db.h = HDX * dx
    db.m = dx ** 2 * db.ro

    class Anchor(db.DamBreak2D):
        t_first = None

        def pre_step(self, solver):
            if self.t_first is None:
                self.t_first = time.perf_counter()

    out_dir = tempfile.mkdtemp(prefix="pysph_anchor_")
    argv = ["--dx", str(dx), "--hdx", str(HDX), "--scheme", "wcsph", "--max-steps", str(args.steps),
            "--disable-output", "--quiet", "-d", out_dir]
    if args.openmp:
        argv.append("--openmp")
    app = Anchor(fname="dam_break_2d")
    t0 = time.perf_counter()
    app.setup(argv)
    t_setup = time.perf_counter() - t0
    fluid, boundary = (next(pa for pa in app.particles if pa.name == name) for name in ("fluid", "boundary"))
    h_f = float(fluid.h[0])
    assert abs(h_f - HDX * dx) < 1e-12 * dx and abs(float(fluid.m[0]) - dx ** 2 * db.ro) < 1e-9, \
        "particle h/m not set from --dx"
    n_f, n_b = fluid.get_number_of_particles(), boundary.get_number_of_particles()
    t1 = time.perf_counter()
    app.solver.solve(show_progress=False)
    t_end = time.perf_counter()
    steps = app.solver.count
    shutil.rmtree(out_dir, ignore_errors=True)
    stepping = t_end - app.t_first
    threads = 1
    if args.openmp:
        from pysph.base.omp_threads import get_number_of_threads
        threads = get_number_of_threads()
    print(json.dumps({
        "dx": dx, "h": h_f, "fluid": n_f, "boundary": n_b, "steps": steps, "threads": threads,
        "setup_s": t_setup, "solve_s": t_end - t1, "stepping_s": stepping,
        "sim_time": app.solver.t, "particle_steps_per_s": (n_f + n_b) * steps / stepping,
    }))


def run_child(dx, steps, openmp, nice=False):
    env = dict(os.environ, OMP_NUM_THREADS="2" if openmp else "1")
    cmd = [sys.executable, os.path.abspath(__file__), "--child", "--dx", str(dx), "--steps", str(steps)]
    if openmp:
        cmd.append("--openmp")
    if nice:
        cmd = ["nice", "-n", "19"] + cmd
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout + proc.stderr)
        raise SystemExit(f"PySPH run failed (dx={dx}, openmp={openmp})")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dx", type=float, nargs="+", default=[0.015, 0.0113, 0.01],
                   help="particle spacings (defaults give about 12 000, 20 000, 25 000 particles)")
    p.add_argument("--steps", type=int, default=200, help="integrator steps per timed run")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--modes", nargs="+", choices=["serial", "omp"], default=["serial", "omp"])
    p.add_argument("--warmup-steps", type=int, default=2)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--openmp", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        return child(args)

    import pysph
    print(f"PySPH {pysph.__version__}, dam_break_2d WCSPH (PECIntegrator, WendlandQuintic, hdx={HDX}), "
          f"{args.steps} steps per run, median of {args.repeats}")
    print(f"{'dx':>8} {'fluid':>7} {'boundary':>8} {'total':>7} {'mode':>10} {'steps':>6} "
          f"{'stepping s':>10} {'particle-steps/s':>17}  (all repeats)")
    for dx in args.dx:
        for mode in args.modes:
            openmp = mode == "omp"
            run_child(dx, args.warmup_steps, openmp, nice=True)  # compile / cache the extension
            runs = [run_child(dx, args.steps, openmp) for _ in range(args.repeats)]
            rates = [r["particle_steps_per_s"] for r in runs]
            r = runs[0]
            label = f"omp x{r['threads']}" if openmp else "serial"
            print(f"{dx:8.5f} {r['fluid']:7d} {r['boundary']:8d} {r['fluid'] + r['boundary']:7d} {label:>10} "
                  f"{r['steps']:6d} {statistics.median(x['stepping_s'] for x in runs):10.3f} "
                  f"{statistics.median(rates):17.4g}  ({', '.join(f'{x:.3g}' for x in rates)})", flush=True)


if __name__ == "__main__":
    main()
