"""Cell linked list (counting sort into square cells, a fraction of the kernel's reach), built in O(N) with Numba."""
import numba
import numpy as np

from .memory import staggered_zeros

# the type of every table of row numbers and positions the kernels read neighbours through (the cells' starts and
# order, the candidates, the ghosts' parents): Numba tests each signed index for a negative value,
# which it wraps, at every array access, and an unsigned one it does not (docs/performance.md, session 20)
ROW_INDEX = np.uint32


class CellGrid:
    """Square cells of side reach / span over the particles' bounding box, clipped to a limiting box.

    A neighbour within `reach` lies at most `span` cells away in x and in y. Cells smaller than the reach
    (span 3) cut the candidates scanned per particle from (6h)^2 to (4.7h)^2 of area for a reach of 2h,
    against the (2h)^2 pi holding the neighbours: pass 2 ran 32 % faster than with span 1 at 20 000
    particles and h = 1.3 dx (run_scripts/benchmark.py). Each build fits the grid to the particles, so a
    rank's grid covers its slab, not the whole flume, and the counting sort stays O(particles).
    Particles outside the limiting box [x_min, x_max] x [y_min, y_max] join the nearest edge cell, which
    keeps every neighbour within `span` cells.
    """

    def __init__(self, x_min, x_max, y_min, y_max, reach, span=3):
        self.span = int(span)
        self.reach = float(reach)
        self.cell = self.reach / self.span
        self.limits = np.array([x_min, x_max, y_min, y_max], float)
        self.x_min, self.y_min, self.ncx, self.ncy = float(x_min), float(y_min), 1, 1
        self.cell_start = np.zeros(2, ROW_INDEX)
        self.order = np.zeros(0, ROW_INDEX)
        self.cell_of = np.zeros(0, np.int64)

    def build(self, x, y, n, kind=None, passive=-1):
        """Sort the first n particles into cells of a grid fitted to them.

        Particles of kind `passive` (the walls' virtual particles: neighbours, never targets) matter only
        within `reach` of the others. The grid covers the others' box widened by the reach, and passive
        particles beyond it go in no cell (cell_of -1, last in `order`): a wall along the whole tank would
        otherwise stretch every rank's grid over the tank, mostly empty cells.
        """
        if len(self.order) < n:
            self.order = staggered_zeros(int(1.25 * n) + 16, ROW_INDEX)
            self.cell_of = staggered_zeros(len(self.order), np.int64)
        if kind is None:
            kind = np.zeros(n, np.int8)
        x_lo, x_hi, y_lo, y_hi = occupied_box(x, y, n, kind, passive, self.reach, *self.limits)
        self.x_min, self.y_min = x_lo, y_lo
        self.ncx = int((x_hi - x_lo) / self.cell) + 1
        self.ncy = int((y_hi - y_lo) / self.cell) + 1
        if len(self.cell_start) < self.ncx * self.ncy + 1:
            self.cell_start = staggered_zeros(int(1.25 * self.ncx * self.ncy) + 16, ROW_INDEX)
        counting_sort(x, y, n, kind, passive, self.x_min, self.y_min, self.cell, self.ncx, self.ncy,
                      self.cell_of, self.cell_start, self.order)

    def cells_of(self, x, y):
        """Cell index of each point in the grid of the last build (points outside join the nearest edge cell)."""
        return cell_indices(x, y, len(x), self.x_min, self.y_min, self.cell, self.ncx, self.ncy)

    def sorted_by_cell(self, x, y, n, kind=None, passive=-1):
        """Permutation that sorts the first n particles by cell (those in no cell last), stable; valid until
        the next build."""
        self.build(x, y, n, kind, passive)
        return self.order[:n]


@numba.njit(cache=True)
def occupied_box(x, y, n, kind, passive, margin, x_min, x_max, y_min, y_max):
    """Bounding box of the first n points not of kind `passive`, widened by `margin` and clipped to
    [x_min, x_max] x [y_min, y_max] (NaNs are ignored); one point at the box's corner if there are none."""
    x_lo, x_hi, y_lo, y_hi = np.inf, -np.inf, np.inf, -np.inf
    for i in range(n):
        if kind[i] != passive:
            x_lo = min(x_lo, x[i])
            x_hi = max(x_hi, x[i])
            y_lo = min(y_lo, y[i])
            y_hi = max(y_hi, y[i])
    if x_lo > x_hi or y_lo > y_hi:
        return x_min, x_min, y_min, y_min
    x_lo = min(max(x_lo - margin, x_min), x_max)
    y_lo = min(max(y_lo - margin, y_min), y_max)
    return x_lo, max(min(x_hi + margin, x_max), x_lo), y_lo, max(min(y_hi + margin, y_max), y_lo)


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
def counting_sort(x, y, n, kind, passive, x_min, y_min, cell, ncx, ncy, cell_of, cell_start, order):
    """Stable counting sort: afterwards cell c holds order[cell_start[c] : cell_start[c + 1]]; particles of
    kind `passive` outside the grid get cell_of -1 and follow the last cell in `order`."""
    n_cells = ncx * ncy
    x_end = x_min + ncx * cell
    y_end = y_min + ncy * cell
    cell_start[: n_cells + 1] = 0
    for i in range(n):
        if kind[i] == passive and not (x_min <= x[i] < x_end and y_min <= y[i] < y_end):
            cell_of[i] = -1
            continue
        c = cell_index(x[i], y[i], x_min, y_min, cell, ncx, ncy)
        cell_of[i] = c
        cell_start[c] += 1
    for c in range(1, n_cells + 1):
        cell_start[c] += cell_start[c - 1]
    # cell_start[c] is now the end of cell c; filling backwards moves it to the start and keeps the order
    for i in range(n - 1, -1, -1):
        c = cell_of[i]
        if c >= 0:
            cell_start[c] -= 1
            order[cell_start[c]] = i
    placed = cell_start[n_cells]
    for i in range(n):
        if cell_of[i] < 0:
            order[placed] = i
            placed += 1


@numba.njit(inline="always", cache=True)
def stencil(c, ncx, ncy, span):
    """Grid rows [first_row, end_row) and columns [first_col, last_col] within `span` cells of cell c.

    Worked out once per particle (row_range took an integer division for each of the stencil's rows before).
    """
    cy = c // ncx
    cx = c - cy * ncx
    return max(cy - span, 0), min(cy + span, ncy - 1) + 1, max(cx - span, 0), min(cx + span, ncx - 1)


@numba.njit(inline="always", cache=True)
def row_range(row, first_col, last_col, ncx, cell_start):
    """Sorted-index range [start, end) of the stencil's cells in grid row `row` (one contiguous run)."""
    return cell_start[row * ncx + first_col], cell_start[row * ncx + last_col + 1]


@numba.njit(cache=True)
def count_pairs_within(x, y, n, radius, cell_of, cell_start, order, ncx, ncy, span):
    """Number of neighbours j != i with |x_i - x_j| < radius, per particle in a cell, through the cell list."""
    counts = np.zeros(n, np.int64)
    r2max = radius * radius
    for i in range(n):
        c = cell_of[i]
        if c < 0:
            continue
        first_row, end_row, first_col, last_col = stencil(c, ncx, ncy, span)
        for row in range(first_row, end_row):
            start, end = row_range(row, first_col, last_col, ncx, cell_start)
            for k in range(start, end):
                j = order[k]
                if j == i:
                    continue
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                if dx * dx + dy * dy < r2max:
                    counts[i] += 1
    return counts


@numba.njit(parallel=True, cache=True)
def list_candidates(n_rows, x, y, kind, target_kind, wall_kind, reach, wall_reach, cell_of, cell_start, order, ncx,
                    ncy, span, table, n_table):
    """Row i of `table` lists, for each particle i < n_rows of `target_kind`, the rows j != i within `reach` of it
    (within `wall_reach` for `wall_kind`), in the cells' order: n_table[i, 0] of `target_kind` from the row's
    front, then n_table[i, 1] of the other kinds from its back, before the row's last slot (0 and 0 for a
    particle of another kind).

    The two parts let the force passes walk a row's water in a loop that asks no kind and stores nothing, which
    the compiler makes four pairs wide. The scan writes every candidate in the cells' order, the last slot taking
    the write of every particle scanned that is not one (no branch); a row that holds ghosts or virtual particles,
    a row near a wall, is then parted (listing each kind at an end of its own as it scans took the build 1.44 times
    as long on condition I's tank). When n_table[i, 0] + n_table[i, 1] reaches the row's length the caller widens
    the table and lists again."""
    reach2 = reach * reach
    wall_reach2 = wall_reach * wall_reach
    last = table.shape[1] - 1
    for i in numba.prange(n_rows):
        n_table[i, 0] = 0
        n_table[i, 1] = 0
        if kind[i] != target_kind:
            continue
        n = 0
        others = 0
        first_row, end_row, first_col, last_col = stencil(cell_of[i], ncx, ncy, span)
        for row in range(first_row, end_row):
            start, end = row_range(row, first_col, last_col, ncx, cell_start)
            for k in range(start, end):
                j = order[k]
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                near = (dx * dx + dy * dy < (wall_reach2 if kind[j] == wall_kind else reach2)) & (j != i)
                table[i, ROW_INDEX(min(n, last))] = j
                n += near
                others += near & (kind[j] != target_kind)
        if others > 0 and n <= last:
            part_row(table, i, n, others, kind, target_kind)
        n_table[i, 0] = n - others
        n_table[i, 1] = others


@numba.njit(inline="always", cache=True)
def part_row(table, i, n, others, kind, target_kind):
    """Row i's n candidates parted in place: those of `target_kind` kept in order at the front, the `others` of
    other kinds moved to the back, before the last slot, the first of them last."""
    last = table.shape[1] - 1
    # the back's slots lie past the candidates unless the row is nearly full; then they are read from a copy
    source = table[i, :n].copy() if last - others < n else table[i, :n]
    front = 0
    back = 0
    for k in range(n):
        j = source[k]
        if kind[j] == target_kind:
            table[i, front] = j
            front += 1
        else:
            table[i, last - 1 - back] = j
            back += 1


@numba.njit(cache=True)
def largest_displacement(n, x, y, x_before, y_before):
    """The largest distance any of the first n particles has moved from (x_before, y_before)."""
    largest2 = 0.0
    for i in range(n):
        dx = x[i] - x_before[i]
        dy = y[i] - y_before[i]
        largest2 = max(largest2, dx * dx + dy * dy)
    return largest2 ** 0.5
