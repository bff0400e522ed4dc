"""One particle set as contiguous arrays, with owned | halo | ghost segments and global ids."""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .memory import staggered_zeros

FLUID = 0
WALL = 1
GHOST = 2

# when a halo row receives a field from its owner: with the positions, before pass 1, or once pass 1 has computed it
BEFORE_PASS_1 = "before pass 1"
AFTER_PASS_1 = "after pass 1"
# how a ghost row gets a field: the parent's value, the parent's position or velocity mirrored across the wall
# line, the parent's tensor mirrored (R S R^T, after pass 1), or a value of the ghost's own (its kind, its wall's
# body, the parent's pressure plus the hydrostatic head)
GHOST_COPY = "copy"
GHOST_MIRROR_VECTOR = "mirror vector"
GHOST_MIRROR_TENSOR = "mirror tensor"
GHOST_OWN = "own"


@dataclass(frozen=True)
class Field:
    """How the solver stores and carries one particle field. `halo` and `ghost` are None for a field no
    neighbour reads (a ghost's row of it is left as it was); `written` puts it in every particle file."""

    dtype: type
    halo: str | None = None
    ghost: str | None = None
    written: bool = False
    checkpointed: bool = True


# Every field a particle carries. State fields are integrated; the rest are outputs of a force evaluation or
# bookkeeping that follows the particle through reordering and migration, which carry every field.
FIELDS = {
    "x": Field(np.float64, BEFORE_PASS_1, GHOST_MIRROR_VECTOR, written=True),
    "y": Field(np.float64, BEFORE_PASS_1, GHOST_MIRROR_VECTOR, written=True),
    "vx": Field(np.float64, BEFORE_PASS_1, GHOST_MIRROR_VECTOR, written=True),
    "vy": Field(np.float64, BEFORE_PASS_1, GHOST_MIRROR_VECTOR, written=True),
    "rho": Field(np.float64, BEFORE_PASS_1, GHOST_COPY, written=True),
    "p": Field(np.float64, BEFORE_PASS_1, GHOST_OWN, written=True),
    "m": Field(np.float64, BEFORE_PASS_1, GHOST_COPY, written=True),
    "kind": Field(np.int8, BEFORE_PASS_1, GHOST_OWN, written=True),
    "body": Field(np.int16, BEFORE_PASS_1, GHOST_OWN, written=True),
    "gid": Field(np.int64, BEFORE_PASS_1, written=True),
    "ax": Field(np.float64), "ay": Field(np.float64), "drho": Field(np.float64),
    "xsph_x": Field(np.float64), "xsph_y": Field(np.float64),
    "sxx": Field(np.float64, AFTER_PASS_1, GHOST_MIRROR_TENSOR),
    "sxy": Field(np.float64, AFTER_PASS_1, GHOST_MIRROR_TENSOR),
    "syy": Field(np.float64, AFTER_PASS_1, GHOST_MIRROR_TENSOR),
    # pass 1's particle concentration, its gradient and the density's rate of change along -grad C: the shifting's
    "grad_c_x": Field(np.float64), "grad_c_y": Field(np.float64), "concentration": Field(np.float64),
    "density_along_shift": Field(np.float64),
    # pass 1's gradient correction, the inverse of the kernel gradient's moment (symmetric), which pass 2 applies
    # at both ends of each pair
    "correction_xx": Field(np.float64, AFTER_PASS_1, GHOST_MIRROR_TENSOR),
    "correction_xy": Field(np.float64, AFTER_PASS_1, GHOST_MIRROR_TENSOR),
    "correction_yy": Field(np.float64, AFTER_PASS_1, GHOST_MIRROR_TENSOR),
    "n_neigh": Field(np.int32),
}


def fields_where(**rule) -> tuple[str, ...]:
    """The names of the fields whose attributes have the given values, in the table's order."""
    return tuple(name for name, f in FIELDS.items() if all(getattr(f, key) == value for key, value in rule.items()))


# what a neighbour's kernels read of a halo particle before pass 1, and after it
HALO_FIELDS = fields_where(halo=BEFORE_PASS_1)
STRAIN_FIELDS = fields_where(halo=AFTER_PASS_1)
# of those, what only the renormalised gradient reads (otherwise the identity everywhere, and not sent)
CORRECTION_FIELDS = ("correction_xx", "correction_xy", "correction_yy")
GHOST_COPIED_FIELDS = fields_where(ghost=GHOST_COPY)
WRITTEN_FIELDS = fields_where(written=True)
CHECKPOINT_FIELDS = fields_where(checkpointed=True)


class ParticleSet:
    """Structure of arrays; rows [0, n_owned) are owned, then n_halo halo copies, then n_ghost ghosts.

    Owned rows hold both water (kind FLUID) and wall virtual particles (kind WALL); halo rows are
    copies of other ranks' owned rows; ghost rows are mirror images placed every step.
    """

    def __init__(self, capacity=0):
        self.capacity = max(int(capacity), 16)
        self.arrays = {name: staggered_zeros(self.capacity, field.dtype) for name, field in FIELDS.items()}
        # each field is also a plain attribute (P.x), kept pointing at the same array as self.arrays: the
        # step reads about a hundred of them, and a __getattr__ lookup cost a tenth of its fixed overhead
        self.__dict__.update(self.arrays)
        self.n_owned = 0
        self.n_halo = 0
        self.n_ghost = 0
        # counts every change of the owned rows (added, removed, reordered): a neighbour list built over rows of an
        # older layout must be built again
        self.layout = 0

    @classmethod
    def of_rows(cls, columns):
        """Owned particles from columns of fields (missing fields zero), in order. The arrays hold those rows and a
        quarter more, as room for particles migrating in: a rank's set sized for the whole initial set kept each of
        P ranks as large as one rank's."""
        particles = cls(len(columns["x"]) * 5 // 4)
        particles.add_owned(**columns)
        return particles

    @property
    def n_total(self):
        return self.n_owned + self.n_halo + self.n_ghost

    def reserve(self, n):
        """Grow every array to hold at least n rows, keeping the contents."""
        if n <= self.capacity:
            return
        new_capacity = max(n, int(1.5 * self.capacity))
        for name, old in self.arrays.items():
            grown = staggered_zeros(new_capacity, old.dtype)
            grown[: self.capacity] = old
            self.arrays[name] = grown
        self.__dict__.update(self.arrays)
        self.capacity = new_capacity

    def add_owned(self, **values):
        """Append owned particles; missing fields are zero. Halo and ghost rows are discarded."""
        n_new = len(values["x"])
        start = self.n_owned
        self.n_halo = self.n_ghost = 0
        self.reserve(start + n_new)
        for name, array in self.arrays.items():
            array[start : start + n_new] = values.get(name, 0)
        self.n_owned += n_new
        self.layout += 1

    def owned(self, name):
        return self.arrays[name][: self.n_owned]

    def fluid_mask(self):
        return self.owned("kind") == FLUID

    def keep_owned(self, keep):
        """Keep only the owned rows where `keep` is true (in order); drops halo and ghost rows."""
        n_keep = int(np.count_nonzero(keep))
        for array in self.arrays.values():
            array[:n_keep] = array[: self.n_owned][keep]
        self.n_owned = n_keep
        self.n_halo = self.n_ghost = 0
        self.layout += 1

    def permute_owned(self, order):
        """Reorder the owned rows so that row k becomes the old row order[k].

        Each field goes through one scratch array per dtype and back, not into a spare copy of the whole set:
        that copy was a fifth of the memory per particle.
        """
        n = self.n_owned
        scratch = self.__dict__.setdefault("_scratch", {})
        for array in self.arrays.values():
            buffer = scratch.get(array.dtype)
            if buffer is None or buffer.shape[0] < n:
                buffer = scratch[array.dtype] = np.empty(max(n, 16) * 5 // 4, array.dtype)
            gather(array, order, n, buffer)
            array[:n] = buffer[:n]
        self.layout += 1


@numba.njit(cache=True)
def outside_box(x, y, box):
    """Where the points (arrays, or one point) lie outside the box (x_min, x_max, y_min, y_max)."""
    x_min, x_max, y_min, y_max = box
    return (x < x_min) | (x > x_max) | (y < y_min) | (y > y_max)


@numba.njit(parallel=True, cache=True)
def mark_escaped(n, kind, x, y, body, box, virtual_limits, leaving):
    """leaving[i] for each of the first n rows that is water outside the box or a virtual particle above its body's
    limit; returns how many of each, in one pass (the NumPy masks took 0.28 ms of condition I's step on each of 2
    ranks, on steps that mostly remove nothing). Every test is made for every row and combined without branches,
    which the compiler makes four rows wide (0.06 against 0.10 ms for 50 000 rows, docs/performance.md, session 25):
    a water row reads the limit of its body, 0, which only a virtual particle's test uses."""
    n_outside = 0
    n_risen = 0
    for i in numba.prange(n):
        outside = (kind[i] == FLUID) & outside_box(x[i], y[i], box)
        risen = (kind[i] == WALL) & (y[i] > virtual_limits[body[i]])
        leaving[i] = outside | risen
        n_outside += outside
        n_risen += risen
    return n_outside, n_risen


@numba.njit(parallel=True, cache=True)
def gather(source, order, n, target):
    for k in numba.prange(n):
        target[k] = source[order[k]]
