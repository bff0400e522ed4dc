"""What the outputs read of a running simulation: whole-domain diagnostics, body forces, SPH interpolation."""
import math

import numpy as np

from .interactions import kernel_sums


class Probes:
    """Measurements of a Simulation's current state over all ranks (each call is collective)."""

    def __init__(self, sim):
        self.sim = sim
        self.latest = {}  # the latest global_diagnostics(), for the progress line

    def global_diagnostics(self) -> dict:
        """Whole-domain sums and extremes for diagnostics.csv."""
        sim = self.sim
        P, domain = sim.particles, sim.domain
        water = P.fluid_mask()
        m = P.owned("m")[water]
        vx, vy, y = P.owned("vx")[water], P.owned("vy")[water], P.owned("y")[water]
        v2 = vx * vx + vy * vy
        x = P.owned("x")[water]
        girder = sim.geometry_description["girder_box"]
        over = ((x >= girder[0]) & (x <= girder[1]) & (y > girder[3]) if girder else np.zeros(0, bool))
        sums = domain.sum([m.sum(), 0.5 * np.sum(m * v2), np.sum(m * sim.case.fluid.gravity * y),
                           np.count_nonzero(water), sim.ledger.n_lost, np.count_nonzero(over)])
        wetted = P.owned("n_neigh")[water] >= sim.case.output.front_min_neighbours
        v2_max, front = domain.max_all([np.max(v2, initial=0.0), np.max(x[wetted], initial=-math.inf)])
        self.latest = {"mass": sums[0], "kinetic_energy": sums[1], "potential_energy": sums[2],
                       "max_speed": math.sqrt(v2_max), "front_x": front, "n_water": int(sums[3]),
                       "n_lost": int(sums[4]), "n_over_girder": int(sums[5])}
        return self.latest

    def body_forces(self):
        """(Fx, Fy, Mz) per body in N/m of span, the reaction of the water on each wall body."""
        sim = self.sim
        evaluation = sim.evaluation
        # the rows the last walk wrote (clear_reaction); none before the first walk (a restart restores the list
        # before it), when the load is zero
        n = min(sim.particles.n_owned, len(evaluation.reaction), len(evaluation.n_candidates))
        near_a_wall = evaluation.n_candidates[:n, 1] > 0
        total = evaluation.reaction[:n][near_a_wall].sum(axis=0)
        return sim.domain.sum(total.ravel()).reshape(total.shape)

    def weight_above(self, heights, width):
        """The weight of the water above each height over all ranks, per unit length of a tank `width` wide: each
        particle counted as a square of its own volume, m / rho, so that one straddling a height counts in part."""
        P = self.sim.particles
        water = P.fluid_mask()
        y, m, rho = P.owned("y")[water], P.owned("m")[water], P.owned("rho")[water]
        side = np.sqrt(m / rho)
        part_above = np.clip((y[None, :] + 0.5 * side - np.asarray(heights, float)[:, None]) / side, 0.0, 1.0)
        return self.sim.domain.sum(self.sim.case.fluid.gravity * (part_above * m).sum(axis=1) / width)

    def interpolate(self, px, py, names, support=False):
        """Shepard-normalised SPH interpolation of water fields at points, over all ranks' water.

        A point with no water within the kernel's reach gets NaN. With `support`, also returns the part of
        the kernel's support the water fills, sum_j (m_j / rho_j) W(x - x_j): about 1 inside the water
        (the kernel's integral), 1/2 on a flat free surface, 0 in air; from the same one reduction.
        """
        sim = self.sim
        P = sim.particles
        g = sim.evaluation.grid
        px = np.ascontiguousarray(px, float)
        py = np.ascontiguousarray(py, float)
        cells = g.cells_of(px, py)
        values = np.stack([getattr(P, name)[: P.n_total] for name in names], axis=1)
        sums, weight = kernel_sums(px, py, P.x, P.y, P.m, P.rho, P.kind, values, P.n_owned, sim.h, cells,
                                   g.cell_start, g.order, g.ncx, g.ncy, g.span)
        total = sim.domain.sum(np.concatenate([sums.ravel(), weight]))
        sums = total[: sums.size].reshape(sums.shape)
        weight = total[sums.size :]
        with np.errstate(invalid="ignore", divide="ignore"):
            values = np.where(weight[:, None] > 0.0, sums / weight[:, None], np.nan)
        return (values, weight) if support else values

    def pressure_force(self, body):
        """(Fx, Fy, Mz) on a body from the SPH-interpolated pressure integrated over its outline, -int p n dl.

        Points every half spacing along each segment; a point with no water in reach is dry (p = 0).
        """
        w = self.sim.walls
        b = w.bodies.index(body)
        start = w.start
        points, normals, lengths = [], [], []
        for s in np.flatnonzero(w.body == b):
            n = max(1, int(np.ceil(w.length[s] / (0.5 * self.sim.case.sph.spacing))))
            t = (np.arange(n) + 0.5) / n * w.length[s]
            points.append(start[s] + t[:, None] * w.tangent[s])
            normals.append(np.repeat(w.normal[s][None, :], n, axis=0))
            lengths.append(np.full(n, w.length[s] / n))
        points, normals, lengths = np.concatenate(points), np.concatenate(normals), np.concatenate(lengths)
        pressure = np.nan_to_num(self.interpolate(points[:, 0], points[:, 1], ["p"])[:, 0])
        force = -(pressure * lengths)[:, None] * normals
        arm = points - w.body_centres[b]
        return np.array([force[:, 0].sum(), force[:, 1].sum(),
                         np.sum(arm[:, 0] * force[:, 1] - arm[:, 1] * force[:, 0])])
