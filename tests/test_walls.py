"""Ghost (mirror) particles and virtual particles of wall segments of any orientation."""
import numpy as np
import pytest

from parsph.particles import FIELDS, FLUID, GHOST, GHOST_MIRROR_TENSOR, STRAIN_FIELDS, WALL
from parsph.walls import (Segment, Walls, assign_ghosts, copy_from_parents, count_ghosts, mirror_tensor,
                          place_ghosts)


def ghosts_of(walls, x, y, vx, vy, reach, gravity_head=0.0):
    """Run the ghost kernels on water particles at (x, y) with velocity (vx, vy)."""
    n = len(x)
    start, tangent, normal, extent, velocity, body, corners = walls.kernel_arrays()
    kind = np.full(n, FLUID, np.int8)
    counts = count_ghosts(x, y, kind, n, FLUID, start, tangent, normal, extent, corners, reach, 0.0)
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    total = n + int(counts.sum())
    arrays = {k: np.zeros(total) for k in ("x", "y", "vx", "vy", "rho", "p", "m")}
    for k, v in (("x", x), ("y", y), ("vx", vx), ("vy", vy)):
        arrays[k][:n] = v
    arrays["rho"][:n] = 1000.0 + np.arange(n)
    arrays["p"][:n] = 10.0 * np.arange(n)
    arrays["m"][:n] = 0.1
    kinds = np.zeros(total, np.int8)
    bodies = np.zeros(total, np.int16)
    parent = np.zeros(total, np.int64)
    first_line = np.zeros(total, np.int64)
    second_line = np.zeros(total, np.int64)
    reflection = np.zeros((total, 4))
    assign_ghosts(x, y, kind, counts, offsets, n, FLUID, start, tangent, normal, extent, corners, reach, 0.0, parent,
                  first_line, second_line)
    place_ghosts(arrays["x"], arrays["y"], arrays["vx"], arrays["vy"], arrays["rho"], arrays["p"], kinds, bodies, n,
                 total, parent, first_line, second_line, GHOST, WALL, start, tangent, normal, extent, velocity, body,
                 corners, reach, False, reflection, gravity_head)
    copy_from_parents(arrays, parent, n, total)
    return arrays, kinds, parent, reflection, counts


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 90.0, 137.0])
def test_ghost_is_mirror_image_in_position_and_velocity(angle_deg):
    t = np.radians(angle_deg)
    a = np.array([0.1, 0.2])
    tangent = np.array([np.cos(t), np.sin(t)])
    normal = np.array([-tangent[1], tangent[0]])
    walls = Walls([Segment(tuple(a), tuple(a + 0.5 * tangent))], 0.01)
    p = a + 0.2 * tangent + 0.013 * normal
    v = np.array([0.3, -0.7])
    arrays, kinds, parent, _, counts = ghosts_of(walls, np.array([p[0]]), np.array([p[1]]), np.array([v[0]]),
                                                 np.array([v[1]]), 0.02)
    assert counts[0] == 1 and kinds[1] == GHOST and parent[1] == 0
    g = np.array([arrays["x"][1], arrays["y"][1]])
    gv = np.array([arrays["vx"][1], arrays["vy"][1]])
    assert np.allclose(g, p - 2 * 0.013 * normal, atol=1e-14)
    assert np.allclose(gv, v - 2 * np.dot(v, normal) * normal, atol=1e-14)  # mirror: normal flips, tangent kept
    assert arrays["rho"][1] == arrays["rho"][0] and arrays["p"][1] == arrays["p"][0] and arrays["m"][1] == 0.1


def test_hydrostatic_ghost_pressure_continues_the_parents_gradient_across_the_wall():
    # a bed at y = 0 and a wall at x = 0: a ghost below the bed is deeper by 2 y, one behind the wall level with it
    walls = Walls([Segment((0.0, 0.0), (1.0, 0.0)), Segment((0.0, 1.0), (0.0, 0.0))], 0.01)
    x, y = np.array([0.5, 0.004]), np.array([0.007, 0.5])
    mirrored, _, parent, _, _ = ghosts_of(walls, x, y, np.zeros(2), np.zeros(2), 0.02)
    hydrostatic, kinds, _, _, _ = ghosts_of(walls, x, y, np.zeros(2), np.zeros(2), 0.02, gravity_head=9.81)
    ghosts = np.flatnonzero(kinds == GHOST)
    assert len(ghosts) == 2
    below, behind = ghosts[parent[ghosts] == 0][0], ghosts[parent[ghosts] == 1][0]
    assert mirrored["p"][below] == mirrored["p"][0] and mirrored["p"][behind] == mirrored["p"][1]
    assert hydrostatic["p"][below] == pytest.approx(hydrostatic["p"][0] + 1000.0 * 9.81 * 2 * 0.007, rel=1e-12)
    assert hydrostatic["p"][behind] == pytest.approx(hydrostatic["p"][1], abs=1e-9)


def test_ghost_velocity_mirrors_relative_to_a_moving_wall():
    # a vertical gate at x = 0 rising at 1 m/s, water on its left (x < 0)
    walls = Walls([Segment((0.0, 0.0), (0.0, 0.3), "gate", (0.0, 1.0))], 0.01)
    arrays, *_ = ghosts_of(walls, np.array([-0.004]), np.array([0.1]), np.array([0.5]), np.array([0.2]), 0.02)
    assert arrays["x"][1] == pytest.approx(0.004)
    assert arrays["vx"][1] == pytest.approx(-0.5)
    assert arrays["vy"][1] == pytest.approx(0.2)  # the tangential component of v - v_wall is kept
    walls.move_to(0.05)  # the segment has moved up 5 cm: a particle at y = 0.02 is now below its end
    arrays, _, _, _, counts = ghosts_of(walls, np.array([-0.004]), np.array([0.02]), np.zeros(1), np.zeros(1), 0.02)
    assert counts[0] == 0


def test_no_ghost_beyond_reach_behind_the_wall_or_past_the_segment_end():
    walls = Walls([Segment((0.0, 0.0), (1.0, 0.0))], 0.01)
    x = np.array([0.5, 0.5, 0.5, 1.2, -0.01])
    y = np.array([0.019, 0.021, -0.005, 0.005, 0.005])
    *_, counts = ghosts_of(walls, x, y, np.zeros(5), np.zeros(5), 0.02)
    assert counts.tolist() == [1, 0, 0, 0, 0]


def test_concave_corner_gets_the_double_mirror_ghost():
    walls = Walls([Segment((0.0, 0.3), (0.0, 0.0)), Segment((0.0, 0.0), (1.0, 0.0))], 0.01)
    assert walls.corners.tolist() == [[0, 1, 0, 1, 0]]  # concave; the shared point ends 0 and starts 1
    arrays, kinds, parent, reflection, counts = ghosts_of(walls, np.array([0.006]), np.array([0.008]),
                                                          np.array([0.2]), np.array([-0.1]), 0.02)
    assert counts[0] == 3
    positions = sorted(zip(np.round(arrays["x"][1:], 12), np.round(arrays["y"][1:], 12)))
    assert positions == sorted([(-0.006, 0.008), (0.006, -0.008), (-0.006, -0.008)])
    corner = int(np.argmin(arrays["x"][1:] + arrays["y"][1:])) + 1
    assert (arrays["vx"][corner], arrays["vy"][corner]) == pytest.approx((-0.2, 0.1))
    assert reflection[corner] == pytest.approx([-1, 0, 0, -1])


def box(x0, y0, x1, y1):
    """A box with water outside: segments clockwise, so the normals point out of it."""
    return Walls([Segment((x1, y0), (x0, y0), "girder"), Segment((x0, y0), (x0, y1), "girder"),
                  Segment((x0, y1), (x1, y1), "girder"), Segment((x1, y1), (x1, y0), "girder")], 0.01)


def test_box_girder_has_four_convex_corners():
    walls = box(1.5, 0.05, 1.6, 0.08)
    assert walls.corners.shape == (4, 5) and np.all(walls.corners[:, 2] == 1)
    assert walls.body_centres[0] == pytest.approx([1.55, 0.065])


@pytest.mark.parametrize("gap, expected", [(0.01, 5), (0.005, 11)])
def test_convex_corner_images_fill_the_body_corner_once(gap, expected):
    # water on a lattice around a box, `gap` off its faces (the paper's layout and the surface-fitted
    # one): the images in the box's corner must be distinct points, as a continuation of the lattice
    dx = 0.01
    walls = box(1.5, 0.05, 1.6, 0.08)
    gx, gy = np.meshgrid(1.5 - gap + dx * np.arange(-3, 6), 0.05 - gap + dx * np.arange(-3, 4))
    x, y = gx.ravel(), gy.ravel()
    near = 0.99 * gap
    outside = ~((x > 1.5 - near) & (x < 1.6 + near) & (y > 0.05 - near) & (y < 0.08 + near))
    x, y = x[outside], y[outside]
    arrays, kinds, *_ = ghosts_of(walls, x, y, np.zeros(len(x)), np.zeros(len(x)), 0.02)
    images = np.round(np.stack([arrays["x"][len(x):], arrays["y"][len(x):]], axis=1), 9)
    # counted by hand from the bisector rule (ties to the lower segment index: bottom 0, left 1, top 2)
    assert len(images) == expected and len(np.unique(images, axis=0)) == len(images)
    if gap == 0.005:
        # surface fitted: the images continue the lattice into the body, its corner cell included
        assert any(np.allclose(p, (1.505, 0.055)) for p in images)
        on_lattice = np.abs((images - (1.505, 0.055)) / dx - np.round((images - (1.505, 0.055)) / dx))
        assert np.all(on_lattice < 1e-6)


def test_convex_corner_beyond_both_faces_gets_no_image():
    walls = box(1.5, 0.05, 1.6, 0.08)
    # beyond both faces; above the top face; above it so near the corner that its image is the left face's
    # to give; below the bottom face
    *_, counts = ghosts_of(walls, np.array([1.495, 1.515, 1.503, 1.55]), np.array([0.086, 0.086, 0.086, 0.04]),
                           np.zeros(4), np.zeros(4), 0.02)
    assert counts.tolist() == [0, 1, 0, 1]


def test_a_rising_gate_leaves_its_corner_with_the_floor_and_then_the_computation():
    walls = Walls([Segment((-1.0, 0.0), (0.0, 0.0)), Segment((0.0, 0.0), (0.0, 0.5), "gate", (0.0, 1.0), 0.6)], 0.01)
    assert walls.corners.tolist() == [[0, 1, 0, 1, 0]]
    assert len(walls.kernel_arrays()[6]) == 1
    walls.move_to(0.01)
    assert len(walls.kernel_arrays()[6]) == 0  # the gate's foot is 1 cm up: no corner any more
    walls.move_to(0.7)
    assert walls.kernel_arrays()[3][1].tolist() == [1.0, -1.0]  # the gate is above 0.6 m: it has left


def test_ghost_strain_tensor_is_mirrored():
    walls = Walls([Segment((0.0, 0.0), (1.0, 0.0))], 0.01)
    arrays, _, parent, reflection, _ = ghosts_of(walls, np.array([0.5]), np.array([0.005]), np.zeros(1),
                                                 np.zeros(1), 0.02)
    sxx, sxy, syy = np.array([1.0, 0]), np.array([0.7, 0]), np.array([-2.0, 0])
    mirror_tensor(sxx, sxy, syy, parent, reflection, 1, 2)
    # reflecting across y = 0 flips the shear and keeps the normal components
    assert (sxx[1], sxy[1], syy[1]) == pytest.approx((1.0, -0.7, -2.0))


def test_the_field_table_gives_a_ghost_every_field_a_neighbour_reads():
    # ghosts are neighbours as halo rows are, so each field the halo carries needs a ghost rule (but the id, which
    # no kernel reads); what it carries after pass 1 are the tensors mirror_tensor mirrors
    assert [name for name, f in FIELDS.items() if f.halo and not f.ghost] == ["gid"]
    assert STRAIN_FIELDS == tuple(name for name, f in FIELDS.items() if f.ghost == GHOST_MIRROR_TENSOR)


def test_surface_fitted_virtual_particles_sit_half_a_spacing_inside_the_solid():
    walls = Walls([Segment((0.0, 0.1), (0.0, 0.0)), Segment((0.0, 0.0), (0.3, 0.0))], 0.01)
    points, *_ = walls.virtual_particles(inset=0.005)
    on_wall = np.isclose(points[:, 0], -0.005)
    on_floor = np.isclose(points[:, 1], -0.005)
    assert np.all(on_wall | on_floor)
    assert np.isclose(points[on_floor, 0].min(), -0.005)  # the concave corner is closed
    girder = box(1.5, 0.05, 1.6, 0.08)
    points, *_ = girder.virtual_particles(inset=0.005)
    # all inside the inset box, its corners included once
    assert np.all((points[:, 0] > 1.5) & (points[:, 0] < 1.6) & (points[:, 1] > 0.05) & (points[:, 1] < 0.08))
    assert len(np.unique(np.round(points, 9), axis=0)) == len(points)


def test_virtual_particles_sit_on_the_walls_at_the_spacing_with_shared_corners_once():
    walls = Walls([Segment((0.0, 0.1), (0.0, 0.0)), Segment((0.0, 0.0), (0.3, 0.0))], 0.01)
    points, bodies, velocities = walls.virtual_particles()
    assert len(points) == 11 + 31 - 1
    d = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min(axis=1) == pytest.approx(np.full(len(points), 0.01))
    assert np.all((np.abs(points[:, 0]) < 1e-12) | (np.abs(points[:, 1]) < 1e-12))


def test_ghosts_assigned_with_a_margin_are_the_exact_ghosts_after_motion_within_it():
    # the small flume's walls: tank, lifting gate (a moving line with a concave corner on the floor while it touches
    # it), floor and the girder's convex corners; water points anywhere near them
    from helpers import SMALL_FLUME

    from parsph import geometry
    from parsph.config import validate
    case = validate(SMALL_FLUME)
    walls = Walls(geometry.build(case).segments, case.sph.spacing)
    rng = np.random.default_rng(4)
    n = 12000
    # a third along the whole bed, a third round the gate, a third round the girder
    x = np.concatenate([rng.uniform(-0.45, 1.05, n // 3), rng.uniform(-0.03, 0.03, n // 3),
                        rng.uniform(0.35, 0.5, n // 3)])
    y = np.concatenate([rng.uniform(-0.01, 0.03, n // 3), rng.uniform(-0.01, 0.3, n // 3),
                        rng.uniform(0.0, 0.07, n // 3)])
    margin = 0.002
    reach = 2.0 * case.smoothing_length
    # the walls move by under half the margin (the gate lifts by 0.9 mm), the particles likewise
    walls.move_to(0.0)
    start, tangent, normal, extent, _, _, corners = walls.kernel_arrays()
    kind = np.full(n, FLUID, np.int8)
    counts = count_ghosts(x, y, kind, n, FLUID, start, tangent, normal, extent, corners, reach, margin)
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    total = n + int(counts.sum())
    parent, first_line, second_line = (np.zeros(total, np.int64) for _ in range(3))
    assign_ghosts(x, y, kind, counts, offsets, n, FLUID, start, tangent, normal, extent, corners, reach, margin,
                  parent, first_line, second_line)
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    step = 0.49 * margin * rng.random(n)
    x_now, y_now = x + step * np.cos(angle), y + step * np.sin(angle)
    walls.move_to(0.49 * margin / np.abs(walls.velocity).max())
    start, tangent, normal, extent, velocity, body, corners = walls.kernel_arrays()
    arrays = {k: np.zeros(total) for k in ("x", "y", "vx", "vy", "rho", "p")}
    arrays["x"][:n], arrays["y"][:n] = x_now, y_now
    kinds, bodies = np.zeros(total, np.int8), np.zeros(total, np.int16)
    place_ghosts(arrays["x"], arrays["y"], arrays["vx"], arrays["vy"], arrays["rho"], arrays["p"], kinds, bodies, n,
                 total, parent, first_line, second_line, GHOST, WALL, start, tangent, normal, extent, velocity, body,
                 corners, reach, True, np.zeros((total, 4)), 0.0)
    active = kinds[n:] == GHOST
    placed = np.stack([parent[n:][active], arrays["x"][n:][active], arrays["y"][n:][active]], axis=1)
    exact, _, exact_parent, _, _ = ghosts_of(walls, x_now, y_now, np.zeros(n), np.zeros(n), reach)
    expected = np.stack([exact_parent[n:], exact["x"][n:], exact["y"][n:]], axis=1)
    # many ghosts, corners' among them, and rows that became inactive
    assert len(expected) > 1000 and np.count_nonzero(second_line[n:][active] >= 0) > 5
    assert np.count_nonzero(~active) > 50
    assert np.array_equal(placed[np.lexsort(placed.T[::-1])], expected[np.lexsort(expected.T[::-1])])
