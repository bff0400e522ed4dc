"""Wall line segments: their virtual particles and the ghost (mirror) particles of water near them."""
from dataclasses import dataclass

import numba
import numpy as np

from .particles import GHOST_COPIED_FIELDS

# where an inactive ghost row waits: farther from everything than any reach, yet finite, since the kernels are
# compiled with fastmath, which assumes no NaN
PARKED = 1.0e30


@dataclass(frozen=True)
class Segment:
    """A straight wall line from `start` to `end`; water lies on its left (normal = tangent turned +90 deg).

    The segment translates rigidly with `velocity` (the gate), and belongs to the named `body`, the unit
    over which wall forces are summed. Its virtual particles leave the computation above `remove_above`,
    and the segment itself once its lower end is above it.
    """

    start: tuple
    end: tuple
    body: str = "walls"
    velocity: tuple = (0.0, 0.0)
    remove_above: float = np.inf


class Walls:
    """All wall segments of a case as arrays for the kernels, with their bodies and corners.

    Corner rule. Ghosts are ordinary neighbours of every water particle, so what matters is that the
    wall's far side near the water is filled with mirror images exactly once. Where two segments meet with
    the water inside the angle (concave: the tank floor and a wall), the quadrant behind both is reached
    by neither face's images, so a particle in reach of both gets a third ghost mirrored across both
    lines. Where they meet with the water outside (convex: the girder's corners), the two faces' images
    overlap in the body's corner; each face keeps only the images that lie closer to its own line than
    to the other face's (on its side of the bisector; a tie goes to the lower segment index), and no
    corner image is added, since a point image of the water beyond the corner would land in the same
    region a third time.
    """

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
        self.remove_above = np.array([s.remove_above for s in self.segments], float)
        self.corners = self._corners()
        self.body_centres = self._body_centres()
        self.time = 0.0
        self.moving = bool(np.any(self.velocity != 0.0))
        self._kernel_arrays = (None, None, None)

    @property
    def start(self):
        return self.start0 + self.velocity * self.time

    @property
    def end(self):
        return self.end0 + self.velocity * self.time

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

    def _corners(self):
        """Rows (a, b, convex, a_shared_at_end, b_shared_at_end) for segments that share an end point."""
        rows = []
        tol = 1e-9 * max(1.0, float(np.max(np.abs(np.concatenate([self.start0, self.end0])))))
        for a in range(len(self.segments)):
            for b in range(a + 1, len(self.segments)):
                for a_end, (pa, oa) in enumerate(((self.start0[a], self.end0[a]), (self.end0[a], self.start0[a]))):
                    for b_end, (pb, ob) in enumerate(((self.start0[b], self.end0[b]), (self.end0[b], self.start0[b]))):
                        if not np.all(np.abs(pa - pb) < tol):
                            continue
                        b_side = np.dot(ob - pb, self.normal[a])
                        a_side = np.dot(oa - pa, self.normal[b])
                        if b_side > tol and a_side > tol:
                            rows.append((a, b, 0, a_end, b_end))
                        elif b_side < -tol and a_side < -tol:
                            rows.append((a, b, 1, a_end, b_end))
        return np.array(rows, np.int64).reshape(-1, 5)

    def active(self):
        """Segments still in the computation: a rising gate leaves once its lower end passes remove_above."""
        return np.minimum(self.start[:, 1], self.end[:, 1]) < self.remove_above

    def virtual_particles(self, inset=0.0):
        """Virtual particles at the wall spacing along every segment, each shared end point placed once.

        With an `inset`, the particles sit that far behind the surface, inside the solid, on the segment
        moved inward, which is shortened at convex corners and lengthened at concave ones so that the
        moved segments still meet.
        """
        ends = np.zeros((len(self.segments), 2))  # how far each end moves outward along the segment
        for a, b, convex, a_end, b_end in self.corners:
            ends[a, a_end] = ends[b, b_end] = -inset if convex else inset
        points, bodies, velocities = [], [], []
        seen = set()
        for s in range(len(self.segments)):
            first = self.start0[s] - ends[s, 0] * self.tangent[s] - inset * self.normal[s]
            last = self.end0[s] + ends[s, 1] * self.tangent[s] - inset * self.normal[s]
            n_gaps = max(1, int(round(np.hypot(*(last - first)) / self.spacing)))
            for k in range(n_gaps + 1):
                point = first + (last - first) * (k / n_gaps)
                key = (round(point[0] / self.spacing * 1e3), round(point[1] / self.spacing * 1e3), self.body[s])
                if key in seen:
                    continue
                seen.add(key)
                points.append(point)
                bodies.append(self.body[s])
                velocities.append(self.velocity[s])
        points = np.array(points, float).reshape(-1, 2)
        return points, np.array(bodies, np.int16), np.array(velocities, float).reshape(-1, 2)

    def kernel_arrays(self):
        """(start, tangent, normal, extent, velocity, body, corners) now, for the kernels.

        `extent[s]` is the range [0, length] of the foot's position along the tangent from `start[s]` over
        which the segment mirrors; a segment that has left gets an empty range. A corner counts while both
        its segments are active and still meet (the gate's lower end leaves the tank floor as it rises).
        Walls that never move build them once; a moving gate rebuilds them at each new time.
        """
        key = self.time if self.moving else 0.0
        if self._kernel_arrays[0] == key:
            return self._kernel_arrays[1]
        start = self.start
        extent, meets, shared_points = corners_at(start, self.end, self.active(), self.length, self.corners)
        arrays = (start, self.tangent, self.normal, extent, self.velocity, self.body, self.corners[meets])
        convex = meets & (self.corners[:, 2] == 1)
        self._kernel_arrays = (key, arrays, shared_points[convex])
        return arrays

    def convex_corners(self):
        """(k, 2) positions now of the convex corners the kernels count (see kernel_arrays), the girder's; built
        with them, so a step that shifts does not rebuild them."""
        self.kernel_arrays()
        return self._kernel_arrays[2]

    def virtual_particle_limits(self):
        """Height above which each body's virtual particles leave the computation."""
        limits = np.full(len(self.bodies), np.inf)
        for b in range(len(self.bodies)):
            limits[b] = self.remove_above[self.body == b].min()
        return limits


@numba.njit(cache=True)
def corners_at(start, end, active, length, corners):
    """Walls.kernel_arrays' mirroring ranges (empty once a segment has left), which corners count (both segments
    active, the shared ends still together) and each corner's shared point, as the first segment's end has it, from
    the segments' ends and activity now, in one compiled call: as NumPy calls on the segments' 2-vectors they took
    0.16-0.22 ms of each of condition I's steps with the gate moving."""
    n = start.shape[0]
    extent = np.empty((n, 2))
    for s in range(n):
        extent[s, 0] = 0.0 if active[s] else 1.0
        extent[s, 1] = length[s] if active[s] else -1.0
    n_corners = corners.shape[0]
    meets = np.zeros(n_corners, np.bool_)
    shared_points = np.empty((n_corners, 2))
    for k in range(n_corners):
        a, b, a_end, b_end = corners[k, 0], corners[k, 1], corners[k, 3], corners[k, 4]
        pa = end[a] if a_end == 1 else start[a]
        pb = end[b] if b_end == 1 else start[b]
        shared_points[k] = pa
        tolerance = 1e-9 * max(1.0, abs(pa[0]), abs(pa[1]))
        meets[k] = active[a] and active[b] and abs(pa[0] - pb[0]) < tolerance and abs(pa[1] - pb[1]) < tolerance
    return extent, meets, shared_points


@numba.njit(inline="always", cache=True)
def _mirror(px, py, pvx, pvy, s, start, normal, velocity):
    """Mirror image of a position and velocity across segment s's line; velocity relative to the wall's."""
    nx = normal[s, 0]
    ny = normal[s, 1]
    d = (px - start[s, 0]) * nx + (py - start[s, 1]) * ny
    vn = (pvx - velocity[s, 0]) * nx + (pvy - velocity[s, 1]) * ny
    return px - 2.0 * d * nx, py - 2.0 * d * ny, pvx - 2.0 * vn * nx, pvy - 2.0 * vn * ny


@numba.njit(inline="always", cache=True)
def _in_reach(px, py, s, start, tangent, normal, extent, reach, margin):
    """True when the point lies on the water side of segment s, closer than reach, its foot on the segment, each
    bound loosened by margin."""
    rx = px - start[s, 0]
    ry = py - start[s, 1]
    d = rx * normal[s, 0] + ry * normal[s, 1]
    t = rx * tangent[s, 0] + ry * tangent[s, 1]
    return d > -margin and d < reach + margin and t >= extent[s, 0] - margin and t <= extent[s, 1] + margin


@numba.njit(inline="always", cache=True)
def _concave_applies(px, py, k, corners, start, tangent, normal, extent, reach, margin):
    """Whether concave corner k gives the particle its double-mirror ghost (in reach of both segments)."""
    return (corners[k, 2] == 0
            and _in_reach(px, py, corners[k, 0], start, tangent, normal, extent, reach, margin)
            and _in_reach(px, py, corners[k, 1], start, tangent, normal, extent, reach, margin))


@numba.njit(inline="always", cache=True)
def _face_image_kept(px, py, s, corners, start, normal, tie):
    """Whether segment s's image of the particle lies on s's side of the bisector of its convex corners.

    Distances within `tie` of each other count as equal, so that lattice points on the bisector are
    decided by the segment index and not by round-off.
    """
    d_own = (px - start[s, 0]) * normal[s, 0] + (py - start[s, 1]) * normal[s, 1]
    gx = px - 2.0 * d_own * normal[s, 0]
    gy = py - 2.0 * d_own * normal[s, 1]
    for k in range(corners.shape[0]):
        if corners[k, 2] != 1 or (corners[k, 0] != s and corners[k, 1] != s):
            continue
        other = corners[k, 1] if corners[k, 0] == s else corners[k, 0]
        d_other = -((gx - start[other, 0]) * normal[other, 0] + (gy - start[other, 1]) * normal[other, 1])
        if d_other < d_own - tie or (abs(d_other - d_own) <= tie and s > other):
            return False
    return True


@numba.njit(inline="always", cache=True)
def _mirrors(px, py, s, corners, start, tangent, normal, extent, reach, margin):
    """Whether segment s mirrors the particle; with a margin > 0, whether it may within that margin's motion (the
    convex corners' rule is then left to the ghost's placing)."""
    return (_in_reach(px, py, s, start, tangent, normal, extent, reach, margin)
            and (margin > 0.0 or _face_image_kept(px, py, s, corners, start, normal, 1e-9 * reach)))


@numba.njit(inline="always", cache=True)
def _corner_applies(px, py, a, b, corners, start, tangent, normal, extent, reach):
    """Whether the concave corner of segments a and b, if it still counts, gives the particle a ghost now."""
    for k in range(corners.shape[0]):
        if corners[k, 0] == a and corners[k, 1] == b:
            return _concave_applies(px, py, k, corners, start, tangent, normal, extent, reach, 0.0)
    return False


@numba.njit(parallel=True, cache=True)
def count_ghosts(x, y, kind, n_src, fluid_kind, start, tangent, normal, extent, corners, reach, margin):
    """Ghost rows per source particle: one per segment that mirrors it, one per concave corner in reach; with a
    margin, one for each that may within that margin's motion of the particle or the walls."""
    counts = np.zeros(n_src, np.int64)
    n_seg = start.shape[0]
    for i in numba.prange(n_src):
        if kind[i] != fluid_kind:
            continue
        c = 0
        for s in range(n_seg):
            if _mirrors(x[i], y[i], s, corners, start, tangent, normal, extent, reach, margin):
                c += 1
        for k in range(corners.shape[0]):
            if _concave_applies(x[i], y[i], k, corners, start, tangent, normal, extent, reach, margin):
                c += 1
        counts[i] = c
    return counts


@numba.njit(parallel=True, cache=True)
def assign_ghosts(x, y, kind, counts, offsets, n_src, fluid_kind, start, tangent, normal, extent, corners, reach,
                  margin, parent, first_line, second_line):
    """The counts[i] ghost rows of particle i, at n_src + offsets[i]: their parent and the wall line they mirror
    across (second_line -1), or the two lines of a concave corner, in count_ghosts' order."""
    n_seg = start.shape[0]
    for i in numba.prange(n_src):
        if kind[i] != fluid_kind or counts[i] == 0:
            continue
        g = n_src + offsets[i]
        for s in range(n_seg):
            if _mirrors(x[i], y[i], s, corners, start, tangent, normal, extent, reach, margin):
                parent[g] = i
                first_line[g] = s
                second_line[g] = -1
                g += 1
        for k in range(corners.shape[0]):
            if _concave_applies(x[i], y[i], k, corners, start, tangent, normal, extent, reach, margin):
                parent[g] = i
                first_line[g] = corners[k, 0]
                second_line[g] = corners[k, 1]
                g += 1


@numba.njit(inline="always", cache=True)
def _reflection(nx, ny):
    """Row-major entries of the reflection I - 2 n n^T."""
    return 1.0 - 2.0 * nx * nx, -2.0 * nx * ny, -2.0 * nx * ny, 1.0 - 2.0 * ny * ny


@numba.njit(parallel=True, cache=True)
def place_ghosts(x, y, vx, vy, rho, p, kind, body, first, last, parent, first_line, second_line, ghost_kind,
                 parked_kind, start, tangent, normal, extent, velocity, seg_body, corners, reach, recheck, reflection,
                 gravity_head):
    """Write the ghost rows [first, last) from their parents now: mirrored position and velocity, its kind and the
    wall's body, and the parent's pressure plus gravity_head * rho * (height of the parent above the ghost):
    gravity_head = g gives the wall the hydrostatic pressure gradient of still water, dp/dn = rho g . n (a fixed
    or steadily moving wall; none of parsph's walls accelerates after the gate's start), 0 the paper's copy. The
    fields copied from the parent follow, see copy_from_parents.

    With `recheck` (rows assigned with a margin), a row whose wall line does not mirror its parent now is parked:
    it waits at PARKED, out of every reach, as `parked_kind` (the walls' virtual particles', which the cell grid
    leaves out when they are far from the water). `reflection[g]` holds the 2x2 reflection (row-major) that
    maps the parent's vectors to the ghost's, so tensors of pass 1 can be mirrored as R S R^T.
    """
    for g in numba.prange(first, last):
        i = parent[g]
        a = first_line[g]
        b = second_line[g]
        if recheck and not (_corner_applies(x[i], y[i], a, b, corners, start, tangent, normal, extent, reach)
                            if b >= 0 else
                            _mirrors(x[i], y[i], a, corners, start, tangent, normal, extent, reach, 0.0)):
            x[g] = PARKED
            y[g] = PARKED
            kind[g] = parked_kind
            continue
        gx, gy, gvx, gvy = _mirror(x[i], y[i], vx[i], vy[i], a, start, normal, velocity)
        r00, r01, r10, r11 = _reflection(normal[a, 0], normal[a, 1])
        if b >= 0:
            gx, gy, gvx, gvy = _mirror(gx, gy, gvx, gvy, b, start, normal, velocity)
            b00, b01, b10, b11 = _reflection(normal[b, 0], normal[b, 1])
            r00, r01, r10, r11 = (b00 * r00 + b01 * r10, b00 * r01 + b01 * r11,
                                  b10 * r00 + b11 * r10, b10 * r01 + b11 * r11)
        x[g] = gx
        y[g] = gy
        vx[g] = gvx
        vy[g] = gvy
        p[g] = p[i] + gravity_head * rho[i] * (y[i] - gy)
        kind[g] = ghost_kind
        body[g] = seg_body[a]
        reflection[g, 0] = r00
        reflection[g, 1] = r01
        reflection[g, 2] = r10
        reflection[g, 3] = r11


def copy_from_parents(arrays: dict[str, np.ndarray], parent: np.ndarray, first: int, last: int) -> None:
    """Give the ghost rows [first, last) their parents' values of every field the field table marks as copied."""
    rows = parent[first:last]
    for name in GHOST_COPIED_FIELDS:
        array = arrays[name]
        array[first:last] = array[rows]


@numba.njit(cache=True)
def mirror_tensor(sxx, sxy, syy, parent, reflection, first, last):
    """Ghost symmetric tensors (the strain rate, the gradient correction) from their parents': S_g = R S_p R^T."""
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
