"""Ghost (mirror) particles and virtual particles of wall segments of any orientation."""
import numpy as np
import pytest

from parsph.particles import FLUID, GHOST
from parsph.walls import Segment, Walls, count_ghosts, fill_ghosts, mirror_strain


def ghosts_of(walls, x, y, vx, vy, reach, offset=0.0):
    """Run the ghost kernels on water particles at (x, y) with velocity (vx, vy)."""
    n = len(x)
    start, tangent, normal, length, velocity, body, corners = walls.kernel_arrays(offset)
    kind = np.full(n, FLUID, np.int8)
    counts = count_ghosts(x, y, kind, n, FLUID, start, tangent, normal, length, corners, reach)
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
    reflection = np.zeros((total, 4))
    fill_ghosts(arrays["x"], arrays["y"], arrays["vx"], arrays["vy"], arrays["rho"], arrays["p"], arrays["m"],
                kinds, bodies, offsets, n, FLUID, GHOST, start, tangent, normal, length, velocity, body, corners,
                reach, parent, reflection)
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
    assert walls.corners.tolist() == [[0, 1]]
    arrays, kinds, parent, reflection, counts = ghosts_of(walls, np.array([0.006]), np.array([0.008]),
                                                          np.array([0.2]), np.array([-0.1]), 0.02)
    assert counts[0] == 3
    positions = sorted(zip(np.round(arrays["x"][1:], 12), np.round(arrays["y"][1:], 12)))
    assert positions == sorted([(-0.006, 0.008), (0.006, -0.008), (-0.006, -0.008)])
    corner = int(np.argmin(arrays["x"][1:] + arrays["y"][1:])) + 1
    assert (arrays["vx"][corner], arrays["vy"][corner]) == pytest.approx((-0.2, 0.1))
    assert reflection[corner] == pytest.approx([-1, 0, 0, -1])


def test_convex_corner_is_not_taken_for_a_concave_one():
    # the top-left corner of a box with water outside: its faces meet at a convex corner
    walls = Walls([Segment((0.0, 0.0), (0.0, 0.1)), Segment((0.0, 0.1), (0.2, 0.1))], 0.01)
    assert walls.corners.shape == (0, 2)


def test_ghost_strain_tensor_is_mirrored():
    walls = Walls([Segment((0.0, 0.0), (1.0, 0.0))], 0.01)
    arrays, _, parent, reflection, _ = ghosts_of(walls, np.array([0.5]), np.array([0.005]), np.zeros(1),
                                                 np.zeros(1), 0.02)
    sxx, sxy, syy = np.array([1.0, 0]), np.array([0.7, 0]), np.array([-2.0, 0])
    mirror_strain(sxx, sxy, syy, parent, reflection, 1, 2)
    # reflecting across y = 0 flips the shear and keeps the normal components
    assert (sxx[1], sxy[1], syy[1]) == pytest.approx((1.0, -0.7, -2.0))


def test_half_spacing_mirror_continues_the_lattice():
    dx = 0.01
    walls = Walls([Segment((0.0, 0.0), (1.0, 0.0))], dx)
    arrays, *_ = ghosts_of(walls, np.array([0.5]), np.array([dx]), np.zeros(1), np.zeros(1), 0.02, offset=dx / 2)
    assert arrays["y"][1] == pytest.approx(0.0)


def test_virtual_particles_sit_on_the_walls_at_the_spacing_with_shared_corners_once():
    walls = Walls([Segment((0.0, 0.1), (0.0, 0.0)), Segment((0.0, 0.0), (0.3, 0.0))], 0.01)
    points, bodies, velocities = walls.virtual_particles()
    assert len(points) == 11 + 31 - 1
    d = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min(axis=1) == pytest.approx(np.full(len(points), 0.01))
    assert np.all((np.abs(points[:, 0]) < 1e-12) | (np.abs(points[:, 1]) < 1e-12))
