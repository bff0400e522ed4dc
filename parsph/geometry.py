"""A case's geometry, from the declaration of its [geometry] type: walls, initial particles, domain box, description."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .formulas import tait_density
from .geometries import geometry_type
from .geometries.base import Box, Geometry
from .particles import FLUID, GHOST, WALL, ParticleSet, outside_box

if TYPE_CHECKING:
    from .config import Case
    from .walls import Walls

# the particle kinds as the outputs' `kind` field holds them
KINDS = {"water": FLUID, "wall": WALL, "ghost": GHOST}


def build(case: Case) -> Geometry:
    """The case's walls and initial water, by the builder of its [geometry] type."""
    return geometry_type(case).build(case)


def domain_box(case: Case) -> Box:
    """(x_min, x_max, y_min, y_max) outside of which water counts as lost (GeometryType.domain_box)."""
    return geometry_type(case).domain_box(case)


def describe(case: Case, bodies: list[str]) -> dict:
    """What postprocessing reads of the geometry instead of deriving it from the case, as run.json and every HDF5
    file's `geometry_description` hold it: the type, the walls' extent, the wall bodies in the order the
    outputs' `body` numbers them, the girder's box (None without one), the body whose load forces.csv
    records, and the codes of the particle kinds."""
    kind = geometry_type(case)
    g = case.geometry
    girder = kind.girder_box(g)
    return {"type": kind.name, "extent": list(kind.extent(g)), "bodies": list(bodies),
            "girder_box": None if girder is None else list(girder), "loaded_body": kind.loaded_body(g),
            "kinds": dict(KINDS)}


def start_state(case: Case, y: np.ndarray, surface_height: float, b_eos: float) -> tuple[np.ndarray, np.ndarray]:
    """The start's water pressure and density at heights y: rho0 g (surface - y) ('hydrostatic') or none
    ('uniform'), and the Tait density of that pressure."""
    if case.sph.initial_pressure == "hydrostatic":
        pressure = case.fluid.rho0 * case.fluid.gravity * (surface_height - y)
    else:
        pressure = np.zeros(len(y))
    return pressure, tait_density(pressure, case.fluid.rho0, b_eos, case.fluid.gamma)


def initial_positions(case: Case, geo: Geometry, walls: Walls) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, y and kind of the whole initial particle set, a row a particle and its row its global id: the water
    lattice (jittered if the case asks), then the walls' virtual particles. Every rank lays out the same set, and
    builds the rest of the fields for its own rows only (initial_columns)."""
    dx = case.sph.spacing
    n_water = len(geo.water_x)
    water_x, water_y = geo.water_x, geo.water_y
    if case.sph.initial_jitter:
        # every rank draws the same numbers, so every rank builds the same initial set
        jitter = np.random.default_rng(case.sph.jitter_seed).uniform(-1.0, 1.0, (2, n_water))
        water_x = water_x + case.sph.initial_jitter * dx * jitter[0]
        water_y = water_y + case.sph.initial_jitter * dx * jitter[1]
    box = domain_box(case)
    outside = outside_box(water_x, water_y, box)
    if np.any(outside):
        raise ValueError(f"{np.count_nonzero(outside)} water particles start outside the domain box {box}")
    points = walls.virtual_particles(case.virtual_inset)[0]
    kind = np.concatenate([np.full(n_water, FLUID, np.int8), np.full(len(points), WALL, np.int8)])
    return np.concatenate([water_x, points[:, 0]]), np.concatenate([water_y, points[:, 1]]), kind


def initial_columns(case: Case, geo: Geometry, walls: Walls, b_eos: float, positions=None,
                    rows=None) -> dict[str, np.ndarray]:
    """Columns of ParticleSet fields for the rows of initial_positions' set (given, or laid out here) where the
    mask `rows` is true, or for every row: the water at rest with hydrostatic or uniform pressure, the Tait
    density of that pressure and the mass rho0 dx^2 or that density times dx^2; the walls' virtual particles with
    their bodies' velocities; global ids."""
    dx = case.sph.spacing
    rho0 = case.fluid.rho0
    x, y, kind = positions if positions is not None else initial_positions(case, geo, walls)
    gid = np.arange(len(x)) if rows is None else np.flatnonzero(rows)
    x, y, kind = x[gid], y[gid], kind[gid]
    water = kind == FLUID
    pressure, density = start_state(case, y[water], geo.surface_height, b_eos)
    rho = np.full(len(gid), rho0)
    rho[water] = density
    p = np.zeros(len(gid))
    p[water] = pressure
    m = np.full(len(gid), rho0 * dx * dx)
    if case.sph.particle_mass == "initial_density":
        m[water] = density * dx * dx
    _, bodies, velocities = walls.virtual_particles(case.virtual_inset)
    wall_row = gid[~water] - len(geo.water_x)
    vx, vy, body = np.zeros(len(gid)), np.zeros(len(gid)), np.zeros(len(gid), np.int16)
    vx[~water] = velocities[wall_row, 0]
    vy[~water] = velocities[wall_row, 1]
    body[~water] = np.asarray(bodies)[wall_row]
    return {"x": x, "y": y, "vx": vx, "vy": vy, "rho": rho, "p": p, "m": m, "kind": kind, "body": body, "gid": gid}


def initial_particles(case: Case, geo: Geometry, walls: Walls, b_eos: float) -> ParticleSet:
    """The whole initial particle set (initial_columns) as one ParticleSet."""
    return ParticleSet.of_rows(initial_columns(case, geo, walls, b_eos))
