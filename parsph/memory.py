"""Per-particle arrays that start at staggered offsets within a memory page, so that one row of many arrays does not
fall in one cache set."""
import itertools

import numpy as np

# Large arrays come from mmap, so each starts at the same offset within its 4 KiB page; the level-1 data cache picks
# a line's set by its offset within the page (64 sets of 64 B lines, 8 ways on these Zen 3 cores), so the twelve
# arrays the pair walk reads at one neighbour's row all competed for the eight lines of one set. Staggered, the walk
# took 0.69-0.70 of its time on one state of condition I (docs/performance.md, session 22).
PAGE = 4096
LINE = 64
# five lines between consecutive arrays' starts: 5 and the 64 sets share no factor, so 64 arrays in a row start in
# 64 different sets
STAGGER = 5 * LINE
_allocated = itertools.count()


def staggered_zeros(shape, dtype=np.float64) -> np.ndarray:
    """np.zeros(shape, dtype), starting STAGGER bytes further into its page than the array allocated before it
    (modulo the page), on a cache line's boundary."""
    dtype = np.dtype(dtype)
    shape = (shape,) if np.isscalar(shape) else tuple(shape)
    n_bytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    raw = np.zeros(n_bytes + PAGE, np.uint8)
    start = (next(_allocated) * STAGGER - raw.ctypes.data) % PAGE
    return raw[start : start + n_bytes].view(dtype).reshape(shape)
