"""The cell linked list finds exactly the pairs a brute-force search finds."""
import numpy as np
import pytest

from parsph.neighbours import CellGrid, count_pairs_within


def brute_force_counts(x, y, radius):
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2
    np.fill_diagonal(d2, np.inf)
    return np.count_nonzero(d2 < radius * radius, axis=1)


@pytest.mark.parametrize("seed, span", [(0, 1), (1, 2), (2, 3), (3, 3)])
def test_cell_list_matches_brute_force_on_random_sets(seed, span):
    rng = np.random.default_rng(seed)
    reach = 0.05
    n = 1500
    x = rng.uniform(-0.1, 1.0, n)
    y = rng.uniform(-0.05, 0.4, n)
    # a third of the points exactly on cell edges and corners, and some outside the box
    edge = rng.random(n) < 0.33
    cell = reach / span
    x[edge] = -0.1 + cell * rng.integers(0, 22 * span, edge.sum())
    on_row = edge & (rng.random(n) < 0.5)
    y[on_row] = -0.05 + cell * rng.integers(0, 9 * span, on_row.sum())
    x[:10] = 1.2  # beyond the box: they join the edge cells and must still find each other
    grid = CellGrid(-0.1, 1.0, -0.05, 0.4, reach, span)
    grid.build(x, y, n)
    counts = count_pairs_within(x, y, n, reach, grid.cell_of, grid.cell_start, grid.order, grid.ncx, grid.ncy,
                                grid.span)
    assert np.array_equal(counts, brute_force_counts(x, y, reach))
    assert counts.sum() > 5 * n  # the sets are dense enough that the comparison means something


def test_cell_sort_is_a_permutation_with_cells_in_row_order():
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 1, 400)
    y = rng.uniform(0, 1, 400)
    grid = CellGrid(0, 1, 0, 1, 0.1)
    grid.build(x, y, 400)
    order = grid.order[:400]
    assert np.array_equal(np.sort(order), np.arange(400))
    assert np.all(np.diff(grid.cell_of[order]) >= 0)
    assert grid.cell_start[grid.ncx * grid.ncy] == 400
