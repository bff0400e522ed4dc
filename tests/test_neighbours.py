"""The cell linked list finds exactly the pairs a brute-force search finds; pass 1 over a table of candidates within a
skin finds what the cell scan finds."""
import numpy as np
import pytest
from helpers import disordered_block, kernel_constants, listed_neighbours, pass_one_sums

from parsph.neighbours import CellGrid, count_pairs_within
from parsph.particles import FLUID, GHOST, WALL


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


def test_wall_particles_far_from_the_water_stay_out_of_the_grid_and_the_water_still_finds_those_near_it():
    rng = np.random.default_rng(7)
    reach = 0.05
    water = 800
    walls = 3000
    # water in a small patch; virtual particles along a floor and a wall 20 reaches long, some near the water
    x = np.concatenate([rng.uniform(0.3, 0.5, water), rng.uniform(-0.1, 1.0, walls)])
    y = np.concatenate([rng.uniform(0.0, 0.2, water), rng.uniform(-0.05, 0.01, walls)])
    kind = np.concatenate([np.zeros(water, np.int8), np.ones(walls, np.int8)])
    n = water + walls
    grid = CellGrid(-0.1, 1.0, -0.05, 0.4, reach, 3)
    grid.build(x, y, n, kind, passive=1)
    order = grid.order[:n]
    assert np.array_equal(np.sort(order), np.arange(n))  # every particle in the permutation, cells first
    in_grid = grid.cell_of[:n] >= 0
    assert np.all(in_grid[:water]) and not np.all(in_grid[water:])
    assert grid.cell_start[grid.ncx * grid.ncy] == np.count_nonzero(in_grid)
    assert grid.ncx * grid.cell < 0.2 + 2 * reach + 2 * grid.cell  # the grid spans the water, not the floor
    counts = count_pairs_within(x, y, n, reach, grid.cell_of, grid.cell_start, grid.order, grid.ncx, grid.ncy,
                                grid.span)
    expected = brute_force_counts(x, y, reach)[:water]
    assert np.array_equal(counts[:water], expected)
    d2_to_walls = (x[:water, None] - x[None, water:]) ** 2 + (y[:water, None] - y[None, water:]) ** 2
    assert np.count_nonzero(d2_to_walls < reach ** 2) > 100  # walls near the water were found among them


@pytest.mark.parametrize("h_over_dx, skin", [(1.0, 0.2), (1.3, 0.5)])
def test_pass_one_over_candidates_within_a_skin_gives_the_sums_over_the_neighbours_alone(h_over_dx, skin):
    x, y, vx, vy, rho, m, h = disordered_block(11, h_over_dx=h_over_dx)
    cells = pass_one_sums(x, y, vx, vy, rho, m, h, renormalise=True)  # without a skin: the neighbours alone
    # the candidates listed at positions up to half the skin away from the ones pass 1 sees
    rng = np.random.default_rng(3)
    angle = rng.uniform(0.0, 2.0 * np.pi, len(x))
    moved = 0.49 * skin * 0.005 * rng.random(len(x))
    table = pass_one_sums(x, y, vx, vy, rho, m, h, renormalise=True, skin=skin * 0.005,
                          listed_at=(x - moved * np.cos(angle), y - moved * np.sin(angle)))
    for name in ("drho", "sxx", "sxy", "syy", "xsph_x", "xsph_y", "concentration", "correction_xx"):
        assert np.allclose(table[name], cells[name], rtol=1e-12, atol=1e-12 * np.abs(cells[name]).max()), name
    assert np.array_equal(table["n_neigh"], cells["n_neigh"])
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2
    np.fill_diagonal(d2, np.inf)
    assert np.array_equal(cells["n_neigh"], np.count_nonzero(d2 < (2 * h) ** 2, axis=1))
    for i in range(len(x)):
        water, others = listed_neighbours(table["candidates"], table["n_candidates"], i)
        neighbours, _ = listed_neighbours(cells["candidates"], cells["n_candidates"], i)
        assert set(neighbours) <= set(water) and len(others) == 0
    assert cells["n_candidates"][:, 0].mean() > 8
    # the skin's candidates beyond the reach were summed too, as exact zeros
    assert table["n_candidates"][:, 0].sum() > cells["n_candidates"][:, 0].sum()


@pytest.mark.parametrize("room", [64, 12])
def test_candidates_list_water_in_front_and_ghosts_and_virtual_particles_behind_and_pass_one_sums_ghosts_like_water(
        room):
    x, y, vx, vy, rho, m, h = disordered_block(11)
    n = len(x)
    kind = np.random.default_rng(5).choice(np.array([FLUID, GHOST, WALL], np.int8), n, p=[0.75, 0.15, 0.1])
    out = pass_one_sums(x, y, vx, vy, rho, m, h, kind=kind, room=room)
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2
    np.fill_diagonal(d2, np.inf)
    r0 = kernel_constants(h).r0
    fitted = 0
    for i in np.flatnonzero(kind == FLUID):
        water, others = (set(row.tolist()) for row in listed_neighbours(out["candidates"], out["n_candidates"], i))
        expected_water = set(np.flatnonzero((d2[i] < (2 * h) ** 2) & (kind == FLUID)).tolist())
        expected_others = set(np.flatnonzero(((d2[i] < (2 * h) ** 2) & (kind == GHOST))
                                             | ((d2[i] < r0 ** 2) & (kind == WALL))).tolist())
        assert out["n_candidates"][i].tolist() == [len(expected_water), len(expected_others)]
        if out["n_candidates"][i].sum() < room:  # else the row overflowed and the caller widens the table
            assert water == expected_water and others == expected_others
            fitted += 1
    assert fitted > 50 and (room == 64) == (fitted == np.count_nonzero(kind == FLUID))
    # the same sums with the ghosts labelled water: ghosts are pass 1's neighbours like water, walls are not
    as_water = pass_one_sums(x, y, vx, vy, rho, m, h, kind=np.where(kind == GHOST, FLUID, kind).astype(np.int8))
    targets = (kind == FLUID) & (out["n_candidates"].sum(axis=1) < room)
    for name in ("drho", "sxx", "sxy", "xsph_x", "concentration"):
        scale = np.abs(as_water[name][targets]).max()
        assert np.allclose(out[name][targets], as_water[name][targets], rtol=0.0, atol=1e-12 * scale), name
