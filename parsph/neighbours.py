"""Cell linked list (counting sort into square cells of the kernel's reach), built in O(N) with Numba."""
import numba
import numpy as np


class CellGrid:
    """A fixed grid of square cells covering the box [x_min, x_max] x [y_min, y_max]."""

    def __init__(self, x_min, x_max, y_min, y_max, reach):
        self.cell = float(reach)
        self.x_min = float(x_min)
        self.y_min = float(y_min)
        self.ncx = max(1, int(np.ceil((x_max - x_min) / reach)))
        self.ncy = max(1, int(np.ceil((y_max - y_min) / reach)))
        self.cell_start = np.zeros(self.ncx * self.ncy + 1, np.int64)
        self.order = np.zeros(0, np.int64)
        self.cell_of = np.zeros(0, np.int64)

    def build(self, x, y, n):
        """Sort the first n particles into cells; particles outside the box join the nearest edge cell."""
        if len(self.order) < n:
            self.order = np.zeros(int(1.25 * n) + 16, np.int64)
            self.cell_of = np.zeros(len(self.order), np.int64)
        counting_sort(x, y, n, self.x_min, self.y_min, self.cell, self.ncx, self.ncy,
                      self.cell_of, self.cell_start, self.order)

    def cells_of(self, x, y):
        """Cell index of each point (points outside the box join the nearest edge cell)."""
        return cell_indices(x, y, len(x), self.x_min, self.y_min, self.cell, self.ncx, self.ncy)

    def sorted_by_cell(self, x, y, n):
        """Permutation that sorts the first n particles by cell, stable (a counting sort)."""
        order = np.empty(n, np.int64)
        counting_sort(x, y, n, self.x_min, self.y_min, self.cell, self.ncx, self.ncy,
                      np.empty(n, np.int64), np.zeros(self.ncx * self.ncy + 1, np.int64), order)
        return order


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
    n_cells = ncx * ncy
    cell_start[:] = 0
    for i in range(n):
        c = cell_index(x[i], y[i], x_min, y_min, cell, ncx, ncy)
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(n_cells):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:n_cells].copy()
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1


@numba.njit(inline="always", cache=True)
def row_range(c, row, ncx, cell_start):
    """Sorted-index range [start, end) of the 3 cells of grid row `row` around cell c (one contiguous run)."""
    cx = c % ncx
    first = row * ncx + max(cx - 1, 0)
    last = row * ncx + min(cx + 1, ncx - 1)
    return cell_start[first], cell_start[last + 1]


@numba.njit(cache=True)
def count_pairs_within(x, y, n, radius, cell_of, cell_start, order, ncx, ncy):
    """Number of neighbours j != i with |x_i - x_j| < radius, per particle, through the cell list."""
    counts = np.zeros(n, np.int64)
    r2max = radius * radius
    for i in range(n):
        c = cell_of[i]
        cy = c // ncx
        for row in range(max(cy - 1, 0), min(cy + 1, ncy - 1) + 1):
            start, end = row_range(c, row, ncx, cell_start)
            for k in range(start, end):
                j = order[k]
                if j == i:
                    continue
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                if dx * dx + dy * dy < r2max:
                    counts[i] += 1
    return counts
