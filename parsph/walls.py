"""Wall line segments: their virtual particles and the ghost (mirror) particles of water near them."""
from dataclasses import dataclass

import numba
import numpy as np


@dataclass(frozen=True)
class Segment:
    """A straight wall line from `start` to `end`; water lies on its left (normal = tangent turned +90 deg).

    The segment translates rigidly with `velocity` (the gate), and belongs to the named `body`, the unit
    over which wall forces are summed.
    """

    start: tuple
    end: tuple
    body: str = "walls"
    velocity: tuple = (0.0, 0.0)


class Walls:
    """All wall segments of a case as arrays for the kernels, with their bodies and concave corners."""

    def __init__(self, segments, spacing):
        self.segments = list(segments)
        self.spacing = float(spacing)
        self.bodies = sorted({s.body for s in self.segments}, key=[s.body for s in self.segments].index)
        start = np.array([s.start for s in self.segments], float).reshape(-1, 2)
        end = np.array([s.end for s in self.segments], float).reshape(-1, 2)
        self.start0 = start
        self.end0 = end
        self.velocity = np.array([s.velocity for s in self.segments], float).reshape(-1, 2)
        self.body = np.array([self.bodies.index(s.body) for s in self.segments], np.int16)
        tangent = end - start
        self.length = np.hypot(tangent[:, 0], tangent[:, 1])
        if np.any(self.length <= 0):
            raise ValueError("a wall segment has zero length")
        self.tangent = tangent / self.length[:, None]
        self.normal = np.stack([-self.tangent[:, 1], self.tangent[:, 0]], axis=1)
        self.corners = self._concave_corners()
        self.body_centres = self._body_centres()
        self.time = 0.0

    @property
    def start(self):
        return self.start0 + self.velocity * self.time

    def move_to(self, time):
        self.time = float(time)

    def _body_centres(self):
        """Length-weighted centroid of each body's outline, the reference point of its moment."""
        mid = 0.5 * (self.start0 + self.end0)
        centres = np.zeros((len(self.bodies), 2))
        for b in range(len(self.bodies)):
            on = self.body == b
            centres[b] = np.average(mid[on], axis=0, weights=self.length[on])
        return centres

    def _concave_corners(self):
        """Pairs of segments sharing an end point with the water inside the angle (e.g. floor and tank wall)."""
        pairs = []
        tol = 1e-9 * max(1.0, float(np.max(np.abs(np.concatenate([self.start0, self.end0])))))
        for a in range(len(self.segments)):
            for b in range(a + 1, len(self.segments)):
                for pa, oa in ((self.start0[a], self.end0[a]), (self.end0[a], self.start0[a])):
                    for pb, ob in ((self.start0[b], self.end0[b]), (self.end0[b], self.start0[b])):
                        if np.all(np.abs(pa - pb) < tol):
                            if np.dot(ob - pb, self.normal[a]) > tol and np.dot(oa - pa, self.normal[b]) > tol:
                                pairs.append((a, b))
        return np.array(pairs, np.int64).reshape(-1, 2)

    def virtual_particles(self):
        """Virtual particles at the wall spacing along every segment, each shared end point placed once."""
        points, bodies, velocities = [], [], []
        seen = set()
        for s, seg in enumerate(self.segments):
            n_gaps = max(1, int(round(self.length[s] / self.spacing)))
            for k in range(n_gaps + 1):
                point = self.start0[s] + (self.end0[s] - self.start0[s]) * (k / n_gaps)
                key = (round(point[0] / self.spacing * 1e3), round(point[1] / self.spacing * 1e3), self.body[s])
                if key in seen:
                    continue
                seen.add(key)
                points.append(point)
                bodies.append(self.body[s])
                velocities.append(self.velocity[s])
        points = np.array(points, float).reshape(-1, 2)
        return points, np.array(bodies, np.int16), np.array(velocities, float).reshape(-1, 2)

    def kernel_arrays(self, mirror_offset=0.0):
        """(start, tangent, normal, length, velocity, body, corners) at the current time, for the kernels.

        `start` is moved `mirror_offset` along the normal into the water: the line ghosts are mirrored across.
        """
        return (np.ascontiguousarray(self.start + mirror_offset * self.normal), self.tangent, self.normal,
                self.length, self.velocity, self.body, self.corners)


@numba.njit(inline="always", cache=True)
def _mirror(px, py, pvx, pvy, s, start, normal, velocity):
    """Mirror image of a position and velocity across segment s's line; velocity relative to the wall's."""
    nx = normal[s, 0]
    ny = normal[s, 1]
    d = (px - start[s, 0]) * nx + (py - start[s, 1]) * ny
    vn = (pvx - velocity[s, 0]) * nx + (pvy - velocity[s, 1]) * ny
    return px - 2.0 * d * nx, py - 2.0 * d * ny, pvx - 2.0 * vn * nx, pvy - 2.0 * vn * ny


@numba.njit(inline="always", cache=True)
def _in_reach(px, py, s, start, tangent, normal, length, reach):
    """True when the point lies on the water side of segment s, closer than reach, its foot on the segment."""
    rx = px - start[s, 0]
    ry = py - start[s, 1]
    d = rx * normal[s, 0] + ry * normal[s, 1]
    t = rx * tangent[s, 0] + ry * tangent[s, 1]
    return d > 0.0 and d < reach and t >= 0.0 and t <= length[s]


@numba.njit(parallel=True, cache=True)
def count_ghosts(x, y, kind, n_src, fluid_kind, start, tangent, normal, length, corners, reach):
    """Ghosts per source particle: one per segment in reach, plus one per concave corner with both in reach."""
    counts = np.zeros(n_src, np.int64)
    n_seg = start.shape[0]
    for i in numba.prange(n_src):
        if kind[i] != fluid_kind:
            continue
        c = 0
        for s in range(n_seg):
            if _in_reach(x[i], y[i], s, start, tangent, normal, length, reach):
                c += 1
        for k in range(corners.shape[0]):
            if (_in_reach(x[i], y[i], corners[k, 0], start, tangent, normal, length, reach)
                    and _in_reach(x[i], y[i], corners[k, 1], start, tangent, normal, length, reach)):
                c += 1
        counts[i] = c
    return counts


@numba.njit(parallel=True, cache=True)
def fill_ghosts(x, y, vx, vy, rho, p, m, kind, body, offsets, n_src, fluid_kind, ghost_kind,
                start, tangent, normal, length, velocity, seg_body, corners, reach, parent, reflection):
    """Write the ghost rows at n_src + offsets[i]: mirrored position and velocity, the parent's other fields.

    `reflection[g]` holds the 2x2 reflection (row-major) that maps the parent's vectors to the ghost's, so
    tensors of pass 1 can be mirrored as R S R^T.
    """
    n_seg = start.shape[0]
    for i in numba.prange(n_src):
        if kind[i] != fluid_kind:
            continue
        g = n_src + offsets[i]
        for s in range(n_seg):
            if _in_reach(x[i], y[i], s, start, tangent, normal, length, reach):
                gx, gy, gvx, gvy = _mirror(x[i], y[i], vx[i], vy[i], s, start, normal, velocity)
                nx = normal[s, 0]
                ny = normal[s, 1]
                _write_ghost(g, i, gx, gy, gvx, gvy, seg_body[s], x, y, vx, vy, rho, p, m, kind, body,
                             ghost_kind, parent)
                reflection[g, 0] = 1.0 - 2.0 * nx * nx
                reflection[g, 1] = -2.0 * nx * ny
                reflection[g, 2] = -2.0 * nx * ny
                reflection[g, 3] = 1.0 - 2.0 * ny * ny
                g += 1
        for k in range(corners.shape[0]):
            a = corners[k, 0]
            b = corners[k, 1]
            if (_in_reach(x[i], y[i], a, start, tangent, normal, length, reach)
                    and _in_reach(x[i], y[i], b, start, tangent, normal, length, reach)):
                gx, gy, gvx, gvy = _mirror(x[i], y[i], vx[i], vy[i], a, start, normal, velocity)
                gx, gy, gvx, gvy = _mirror(gx, gy, gvx, gvy, b, start, normal, velocity)
                _write_ghost(g, i, gx, gy, gvx, gvy, seg_body[a], x, y, vx, vy, rho, p, m, kind, body,
                             ghost_kind, parent)
                ax, ay = normal[a, 0], normal[a, 1]
                bx, by = normal[b, 0], normal[b, 1]
                # R = R_b R_a with R_s = I - 2 n_s n_s^T
                r00 = (1 - 2 * bx * bx) * (1 - 2 * ax * ax) + (-2 * bx * by) * (-2 * ax * ay)
                r01 = (1 - 2 * bx * bx) * (-2 * ax * ay) + (-2 * bx * by) * (1 - 2 * ay * ay)
                r10 = (-2 * bx * by) * (1 - 2 * ax * ax) + (1 - 2 * by * by) * (-2 * ax * ay)
                r11 = (-2 * bx * by) * (-2 * ax * ay) + (1 - 2 * by * by) * (1 - 2 * ay * ay)
                reflection[g, 0] = r00
                reflection[g, 1] = r01
                reflection[g, 2] = r10
                reflection[g, 3] = r11
                g += 1


@numba.njit(inline="always", cache=True)
def _write_ghost(g, i, gx, gy, gvx, gvy, ghost_body, x, y, vx, vy, rho, p, m, kind, body, ghost_kind, parent):
    x[g] = gx
    y[g] = gy
    vx[g] = gvx
    vy[g] = gvy
    rho[g] = rho[i]
    p[g] = p[i]
    m[g] = m[i]
    kind[g] = ghost_kind
    body[g] = ghost_body
    parent[g] = i


@numba.njit(cache=True)
def mirror_strain(sxx, sxy, syy, parent, reflection, first, last):
    """Ghost strain-rate tensors from their parents': S_g = R S_p R^T."""
    for g in range(first, last):
        i = parent[g]
        r00 = reflection[g, 0]
        r01 = reflection[g, 1]
        r10 = reflection[g, 2]
        r11 = reflection[g, 3]
        a = sxx[i]
        b = sxy[i]
        d = syy[i]
        sxx[g] = r00 * (r00 * a + r01 * b) + r01 * (r00 * b + r01 * d)
        sxy[g] = r00 * (r10 * a + r11 * b) + r01 * (r10 * b + r11 * d)
        syy[g] = r10 * (r10 * a + r11 * b) + r11 * (r10 * b + r11 * d)
