"""Small cases built in memory for the tests, and how the tests launch MPI jobs."""
import copy
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from parsph.config import validate
from parsph.formulas import tait_coefficient
from parsph.interactions import KernelConstants, pass_one
from parsph.neighbours import ROW_INDEX, CellGrid, list_candidates
from parsph.particles import FLUID, WALL
from parsph.solver import Simulation

MARTIN_MOYCE_A = 0.05715  # m, column width a of Martin & Moyce (1952), n^2 = 2

TANK = {
    "case": {"name": "test"},
    "geometry": {"type": "tank", "length": 0.2, "wall_height": 0.15, "water_length": 0.2, "water_height": 0.1},
    "sph": {"spacing": 0.005},
    "time": {"end_time": 0.1},
    "output": {"progress": False},
}

SMALL_FLUME = {
    "case": {"name": "small_flume"},
    "geometry": {"type": "flume", "tank_length": 0.4, "tank_wall_height": 0.3, "water_height": 0.15,
                 "flume_length": 1.0, "gate_height": 0.25, "gate_removal_height": 0.3, "girder_x": 0.4,
                 "girder_width": 0.05, "girder_depth": 0.03, "girder_bottom": 0.02, "span": 0.1},
    "sph": {"spacing": 0.005},
    "time": {"end_time": 0.7},
    "output": {"progress": False},
}


def merged(base, **sections):
    """A copy of a raw case with the given section tables merged over it."""
    raw = copy.deepcopy(base)
    for section, values in sections.items():
        raw.setdefault(section, {}).update(values)
    return raw


def toml_text(raw):
    """A raw case (tables of scalars and lists, or lists of such tables) as TOML text, for the tests that
    run the command line."""
    def literal(value):
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, str):
            return '"' + value.replace('"', '\\"') + '"'
        if isinstance(value, list):
            return "[" + ", ".join(map(literal, value)) + "]"
        return repr(value)
    def table(header, values):
        return f"{header}\n" + "".join(f"{key} = {literal(v)}\n" for key, v in values.items())
    return "".join("".join(table(f"[[{section}]]", t) for t in values) if isinstance(values, list)
                   else table(f"[{section}]", values) for section, values in raw.items())


def tank_case(**sections):
    """A closed tank case; keyword arguments are section tables merged over the defaults."""
    return validate(merged(TANK, **sections))


def small_flume(**sections):
    """A scaled-down flume (reservoir 0.4 m x 0.15 m, gate, 1 m dry bed, girder at 0.4 m), for the CI."""
    return validate(merged(SMALL_FLUME, **sections))


def martin_moyce_case(columns, **sph):
    """The Martin & Moyce column (a wide, 2a high) in a long tank, `columns` particles across a."""
    a = MARTIN_MOYCE_A
    return tank_case(geometry={"length": 8 * a, "wall_height": 3 * a, "water_length": a, "water_height": 2 * a},
                     sph={"spacing": a / columns, **sph}, time={"end_time": 3.4 / (2 * 9.81 / a) ** 0.5})


MPI_SCRIPTS = Path(__file__).parent / "mpi"
# the launcher of the MPI that mpi4py was built against: the one set-up links into the virtual environment
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")


def mpirun(ranks, script, *args, timeout=600):
    """Run tests/mpi/SCRIPT under mpiexec -n RANKS with this Python; returns the CompletedProcess."""
    assert MPIEXEC, "mpiexec is not on PATH: run_scripts/setup_env.sh installs MPICH"
    return subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, str(MPI_SCRIPTS / script), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def parsph_command(ranks, *args):
    """The command line of `parsph ARGS...` under mpiexec -n RANKS."""
    return [MPIEXEC, "-n", str(ranks), sys.executable, "-m", "parsph.cli", *map(str, args)]


def run_parsph(ranks, *args, timeout=600):
    """Run `parsph ARGS...` under mpiexec -n RANKS; it must succeed (its stderr is the failure message)."""
    done = subprocess.run(parsph_command(ranks, *args), capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr
    return done


def disordered_block(seed, dx=0.005, h_over_dx=1.0, side=24):
    """A lattice of water, jittered by a third of a spacing, with random velocities and densities."""
    rng = np.random.default_rng(seed)
    ix, iy = np.meshgrid(np.arange(side), np.arange(side))
    x = (ix.ravel() + rng.uniform(-0.33, 0.33, side * side)) * dx
    y = (iy.ravel() + rng.uniform(-0.33, 0.33, side * side)) * dx
    n = len(x)
    vx, vy = rng.normal(0.0, 1.0, n), rng.normal(0.0, 1.0, n)
    rho = 1000.0 * (1.0 + rng.uniform(-0.01, 0.01, n))
    m = 1000.0 * dx * dx * (1.0 + rng.uniform(-0.05, 0.05, n))
    return x, y, vx, vy, rho, m, h_over_dx * dx


def pass_one_sums(x, y, vx, vy, rho, m, h, diffusion=0.0, rho_diffused=None, renormalise=False, skin=0.0,
                  listed_at=None, kind=None, room=64, shifting=True):
    """Pass 1's outputs (drho, strain rates, XSPH sums, gradient correction) for water particles with no wall
    anywhere near (or of the kinds `kind`), over the table of candidates (`candidates`, `n_candidates`, `room` slots
    a row) within 2h + skin (virtual particles within r0 + skin) of the positions `listed_at` (default: x, y); the
    rows that overflow their room are left at zero.
    Without `shifting`, `diffusion` and `renormalise` the kernel compiled for the paper's scheme runs."""
    n = len(x)
    kind = np.full(n, FLUID, np.int8) if kind is None else kind
    constants = kernel_constants(h, diffusion=diffusion, shifting=shifting, renormalise=renormalise)
    candidates, n_candidates = np.zeros((n, room), ROW_INDEX), np.zeros((n, 2), np.int32)
    x_listed, y_listed = (x, y) if listed_at is None else listed_at
    grid = CellGrid(x.min() - 1.0, x.max() + 1.0, y.min() - 1.0, y.max() + 1.0, 2 * h + skin)
    grid.build(x_listed, y_listed, n)
    list_candidates(n, x_listed, y_listed, kind, FLUID, WALL, 2 * h + skin, constants.r0 + skin, grid.cell_of,
                    grid.cell_start, grid.order, grid.ncx, grid.ncy, grid.span, candidates, n_candidates)
    out = {k: np.zeros(n) for k in ("drho", "sxx", "sxy", "syy", "xsph_x", "xsph_y", "grad_c_x", "grad_c_y",
                                    "concentration", "density_along_shift", "correction_xx", "correction_xy",
                                    "correction_yy")}
    n_neigh = np.zeros(n, np.int32)
    # the rows that fit their room (a row that overflows is widened by the solver before any pass reads it)
    fitting = np.flatnonzero(n_candidates.sum(axis=1) < room)
    pass_one(constants, fitting, x, y, vx, vy, rho, m, m / rho, kind, candidates, n_candidates, out["drho"],
             out["sxx"], out["sxy"], out["syy"], out["xsph_x"], out["xsph_y"], out["grad_c_x"], out["grad_c_y"],
             out["concentration"], out["density_along_shift"], out["correction_xx"], out["correction_xy"],
             out["correction_yy"], n_neigh, rho if rho_diffused is None else rho_diffused)
    out["candidates"], out["n_candidates"], out["n_neigh"] = candidates, n_candidates, n_neigh
    return out


def listed_neighbours(candidates, n_candidates, i):
    """Row i of the candidates' table: its water (from the front) and its ghosts and virtual particles (from the
    back, before the last slot)."""
    last = candidates.shape[1] - 1
    return candidates[i, : n_candidates[i, 0]], candidates[i, last - n_candidates[i, 1] : last]


def kernel_constants(h, **replaced):
    """The constants a run of the tank case at spacing h (so the wall force reaches h) hands the force kernels, with
    the named ones replaced."""
    case = tank_case(sph={"spacing": h})
    b_eos = tait_coefficient(case.fluid.rho0, case.fluid.gravity, case.eos_height, case.fluid.gamma)
    return KernelConstants.of_case(case, b_eos)._replace(**replaced)


def mean_pressure_over_weight_above(comm, spacing=0.005, since=0.4, end=0.5, **sph):
    """The modern scheme's still tank (with the `sph` keys changed): the centre line's pressure over the weight of
    the water above, mean over [since, end] read every 10 steps, at mid-depth and 0.1 of the depth above the bed."""
    case = tank_case(sph={"scheme": "modern", "spacing": spacing, **sph}, time={"end_time": end})
    sim = Simulation(case, comm)
    depth, length = case.geometry.water_height, case.geometry.length
    heights = np.array([0.5, 0.1]) * depth
    ratios = []
    while sim.time < end - 1e-9:
        sim.step(sim.next_dt())
        if sim.time >= since and sim.step_count % 10 == 0:
            ratios.append(sim.probes.interpolate(np.full(2, 0.5 * length), heights, ["p"])[:, 0]
                          / sim.probes.weight_above(heights, length))
    return np.mean(ratios, axis=0) - 1.0
