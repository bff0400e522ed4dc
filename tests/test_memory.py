"""Arrays placed apart within their pages: what keeps the pair walk's arrays out of one cache set."""
import numpy as np

from parsph.memory import LINE, PAGE, staggered_zeros
from parsph.particles import ParticleSet


def test_staggered_arrays_are_zeros_of_the_shape_asked_on_a_line_boundary():
    for shape, dtype in ((1000, np.float64), ((300, 24), np.uint32), ((0, 2), np.int32), (5, np.int8)):
        array = staggered_zeros(shape, dtype)
        assert array.shape == (shape if isinstance(shape, tuple) else (shape,))
        assert array.dtype == dtype and array.flags.c_contiguous and array.flags.writeable
        assert not array.any()
        # (an empty array has no data to place: NumPy may point it anywhere)
        assert array.size == 0 or array.ctypes.data % LINE == 0


def test_sixty_four_arrays_in_a_row_start_in_sixty_four_cache_sets():
    """Large arrays (from mmap, each at one offset of its page) would all map to one set of the level-1 cache."""
    offsets = {staggered_zeros(200_000).ctypes.data % PAGE for _ in range(PAGE // LINE)}
    assert len(offsets) == PAGE // LINE


def test_a_particle_sets_fields_start_at_different_offsets_also_after_growing():
    particles = ParticleSet(150_000)
    walked = ("x", "y", "vx", "vy", "rho", "m", "sxx", "sxy", "syy", "ax", "ay", "drho")
    assert len({particles.arrays[name].ctypes.data % PAGE for name in walked}) == len(walked)
    particles.reserve(400_000)
    assert len({particles.arrays[name].ctypes.data % PAGE for name in walked}) == len(walked)
