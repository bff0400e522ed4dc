"""The particle ledger: which particles left the run and why, and the id checksum that shows none went missing."""
from dataclasses import dataclass, field

import numpy as np

from .particles import FLUID, mark_escaped

PER_RANK = {"over_ranks": "sum"}  # a rank's own share: a checkpoint holds the sum over ranks, rank 0 takes it back


@dataclass
class ParticleLedger:
    """The initial counts and id sum, and this rank's removals since; only the removals' sums over ranks mean
    anything (a particle is removed by whichever rank owns it then)."""

    n_water_initial: int
    n_particles_initial: int
    gid_checksum_initial: float
    n_removed: int = field(default=0, metadata=PER_RANK)
    removed_gid_sum: float = field(default=0.0, metadata=PER_RANK)
    n_lost: int = field(default=0, metadata=PER_RANK)  # water that left the domain box (also in n_removed)

    @classmethod
    def of_initial_set(cls, kind, gid):
        """The ledger of a whole initial particle set, from its kinds and global ids, before any rank keeps its own
        slab of it."""
        return cls(int(np.count_nonzero(kind == FLUID)), len(gid), float(np.sum(gid, dtype=np.float64)))

    def remove_escaped(self, particles, box, virtual_limits):
        """Drop the water that left the domain box (lost) and the virtual particles risen above their body's
        limit: the gate leaves the computation row by row as it lifts."""
        P = particles
        leaving = np.empty(P.n_owned, np.bool_)
        n_outside, n_risen = mark_escaped(P.n_owned, P.kind, P.x, P.y, P.body, box, virtual_limits, leaving)
        self.n_lost += n_outside
        if n_outside or n_risen:
            self.forget(P, leaving)

    def forget(self, particles, leaving):
        """Remove the owned rows where `leaving` is true, keeping count for the id checksum."""
        self.n_removed += int(np.count_nonzero(leaving))
        self.removed_gid_sum += float(np.sum(particles.owned("gid")[leaving], dtype=np.float64))
        particles.keep_owned(~leaving)

    def check(self, domain, particles, step):
        """All ranks together: the particles still owned are exactly the initial ones less the removed ones."""
        removed, removed_gids = domain.sum([self.n_removed, self.removed_gid_sum])
        domain.check_particles(particles.owned("gid"), self.n_particles_initial - int(removed),
                               self.gid_checksum_initial - removed_gids, step)
