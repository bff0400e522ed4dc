"""Cell linked list (counting sort into square cells, a fraction of the kernel's reach), built in O(N) with Numba."""
import numba
import numpy as np


class CellGrid:
    """Square cells of side reach / span over the particles' bounding box, clipped to a limiting box.

    A neighbour within `reach` lies at most `span` cells away in x and in y. Cells smaller than the reach
    (span 3) cut the candidates scanned per particle from (6h)^2 to (4.7h)^2 of area for a reach of 2h,
    against the (2h)^2 pi holding the neighbours: pass 2 ran 32 % faster than with span 1 at 20 000
    particles and h = 1.3 dx (run_scripts/benchmark.py). Each build fits the grid to the occupied box, so a
    rank's grid covers its slab, not the whole flume, and the counting sort stays O(particles). Particles
    outside the limiting box [x_min, x_max] x [y_min, y_max] join the nearest edge cell, which keeps every
    neighbour within `span` cells.
    """

    def __init__(self, x_min, x_max, y_min, y_max, reach, span=3):
        self.span = int(span)
        self.cell = float(reach) / self.span
        self.limits = np.array([x_min, x_max, y_min, y_max], float)
        self.x_min, self.y_min, self.ncx, self.ncy = float(x_min), float(y_min), 1, 1
        self.cell_start = np.zeros(2, np.int64)
        self.order = np.zeros(0, np.int64)
        self.cell_of = np.zeros(0, np.int64)

    def build(self, x, y, n):
        """Sort the first n particles into cells of a grid fitted to them."""
        if len(self.order) < n:
            self.order = np.zeros(int(1.25 * n) + 16, np.int64)
            self.cell_of = np.zeros(len(self.order), np.int64)
        x_lo, x_hi, y_lo, y_hi = occupied_box(x, y, n, *self.limits)
        self.x_min, self.y_min = x_lo, y_lo
        self.ncx = int((x_hi - x_lo) / self.cell) + 1
        self.ncy = int((y_hi - y_lo) / self.cell) + 1
        if len(self.cell_start) < self.ncx * self.ncy + 1:
            self.cell_start = np.zeros(int(1.25 * self.ncx * self.ncy) + 16, np.int64)
        counting_sort(x, y, n, self.x_min, self.y_min, self.cell, self.ncx, self.ncy,
                      self.cell_of, self.cell_start, self.order)

    def cells_of(self, x, y):
        """Cell index of each point in the grid of the last build (points outside join the nearest edge cell)."""
        return cell_indices(x, y, len(x), self.x_min, self.y_min, self.cell, self.ncx, self.ncy)

    def sorted_by_cell(self, x, y, n):
        """Permutation that sorts the first n particles by cell, stable; valid until the next build."""
        self.build(x, y, n)
        return self.order[:n]


@numba.njit(cache=True)
def occupied_box(x, y, n, x_min, x_max, y_min, y_max):
    """Bounding box of the first n points, clipped to [x_min, x_max] x [y_min, y_max] (NaNs are ignored)."""
    x_lo, x_hi, y_lo, y_hi = x_max, x_min, y_max, y_min
    for i in range(n):
        x_lo = min(x_lo, x[i])
        x_hi = max(x_hi, x[i])
        y_lo = min(y_lo, y[i])
        y_hi = max(y_hi, y[i])
    x_lo = max(x_lo, x_min)
    y_lo = max(y_lo, y_min)
    return x_lo, max(min(x_hi, x_max), x_lo), y_lo, max(min(y_hi, y_max), y_lo)


@numba.njit(cache=True)
def cell_index(x, y, x_min, y_min, cell, ncx, ncy):
    cx = min(max(int((x - x_min) / cell), 0), ncx - 1)
    cy = min(max(int((y - y_min) / cell), 0), ncy - 1)
    return cy * ncx + cx


@numba.njit(cache=True)
def cell_indices(x, y, n, x_min, y_min, cell, ncx, ncy):
    keys = np.empty(n, np.int64)
    for i in range(n):
        keys[i] = cell_index(x[i], y[i], x_min, y_min, cell, ncx, ncy)
    return keys


@numba.njit(cache=True)
def counting_sort(x, y, n, x_min, y_min, cell, ncx, ncy, cell_of, cell_start, order):
    """Stable counting sort: afterwards cell c holds order[cell_start[c] : cell_start[c + 1]]."""
    n_cells = ncx * ncy
    cell_start[: n_cells + 1] = 0
    for i in range(n):
        c = cell_index(x[i], y[i], x_min, y_min, cell, ncx, ncy)
        cell_of[i] = c
        cell_start[c] += 1
    for c in range(1, n_cells + 1):
        cell_start[c] += cell_start[c - 1]
    # cell_start[c] is now the end of cell c; filling backwards moves it to the start and keeps the order
    for i in range(n - 1, -1, -1):
        c = cell_of[i]
        cell_start[c] -= 1
        order[cell_start[c]] = i


@numba.njit(inline="always", cache=True)
def stencil_rows(c, ncx, ncy, span):
    """Grid rows [first, last) within `span` rows of cell c."""
    cy = c // ncx
    return max(cy - span, 0), min(cy + span, ncy - 1) + 1


@numba.njit(inline="always", cache=True)
def row_range(c, row, ncx, span, cell_start):
    """Sorted-index range [start, end) of the 2 span + 1 cells of grid row `row` around cell c (one
    contiguous run)."""
    cx = c % ncx
    first = row * ncx + max(cx - span, 0)
    last = row * ncx + min(cx + span, ncx - 1)
    return cell_start[first], cell_start[last + 1]


@numba.njit(cache=True)
def count_pairs_within(x, y, n, radius, cell_of, cell_start, order, ncx, ncy, span):
    """Number of neighbours j != i with |x_i - x_j| < radius, per particle, through the cell list."""
    counts = np.zeros(n, np.int64)
    r2max = radius * radius
    for i in range(n):
        c = cell_of[i]
        first_row, end_row = stencil_rows(c, ncx, ncy, span)
        for row in range(first_row, end_row):
            start, end = row_range(c, row, ncx, span, cell_start)
            for k in range(start, end):
                j = order[k]
                if j == i:
                    continue
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                if dx * dx + dy * dy < r2max:
                    counts[i] += 1
    return counts
