"""Checkpoints: every owned field, the run's counters and its particle ledger, written and read back by one code."""
import json
from dataclasses import dataclass, field, fields

import numpy as np

from . import hdf5io
from .ledger import PER_RANK, ParticleLedger
from .particles import CHECKPOINT_FIELDS, ParticleSet

SLOWEST = {"over_ranks": "max"}  # the file holds the largest over ranks, every rank takes it back


@dataclass
class RunCounters:
    """Where the run stands and what it has done; with the ledger, all a continued run needs besides the
    particles. Each field is one attribute of a checkpoint file."""

    time: float = 0.0
    step: int = 0
    last_dt: float = 0.0
    evaluations: int = 0
    particle_evaluations: int = field(default=0, metadata=PER_RANK)
    wall_seconds: float = field(default=0.0, metadata=SLOWEST)


def attributes(domain, *records):
    """The fields of dataclass records as file attributes, per-rank fields summed and slowest-rank fields maximised
    over ranks (collective)."""
    plain, summed, slowest = {}, {}, {}
    for record in records:
        for f in fields(record):
            kind = f.metadata.get("over_ranks")
            target = summed if kind == "sum" else slowest if kind == "max" else plain
            target[f.name] = (f.type, getattr(record, f.name))
    reduced = {**dict(zip(summed, domain.sum([v for _, v in summed.values()]))),
               **dict(zip(slowest, domain.max_all([v for _, v in slowest.values()])))}
    types = {**summed, **slowest}
    return {**{name: value for name, (_, value) in plain.items()},
            **{name: types[name][0](value) for name, value in reduced.items()}}


def record_from(cls, attrs, first_rank):
    """A dataclass record back from file attributes: per-rank fields go to the first rank, zero elsewhere."""
    return cls(**{f.name: f.type(attrs[f.name]) if first_rank or f.metadata.get("over_ranks") != "sum"
                  else f.type(0) for f in fields(cls)})


def save(path, sim, mode, plugin_states):
    """Write a checkpoint of the state at the end of a step, by all ranks into one file.

    The accelerations and XSPH sums of the last evaluation drive the next step's first kick, so they are stored
    with the other fields rather than recomputed; so is what the neighbour list was built from, for the continued
    run to build the same list.
    """
    particles = sim.particles
    listed = sim.evaluation.list_state(particles)
    if sim.domain.max(0.0 if listed else 1.0) > 0.0:
        listed = {}  # every rank writes the same datasets
    listed_time = {"listed_time": sim.evaluation.list_time} if listed else {}
    attrs = hdf5io.file_attributes(sim, **attributes(sim.domain, sim.counters, sim.ledger), cuts=sim.domain.cuts,
                                   must_migrate=sim.redistribution.must_migrate, plugins=json.dumps(plugin_states),
                                   hdf5_mode=mode, **listed_time)
    hdf5io.write_particles(path, sim.domain.comm, mode,
                           {**{name: particles.owned(name) for name in CHECKPOINT_FIELDS}, **listed}, attrs)


@dataclass
class RunState:
    """What a run goes on from on this rank, from a checkpoint (restore) or the case (ownership.initial_state)."""

    particles: ParticleSet
    counters: RunCounters
    ledger: ParticleLedger
    plugin_states: dict
    must_migrate: bool
    # what the neighbour list was built from (ForceEvaluation.list_state), on the checkpoint's rank count only
    listed: dict = field(default_factory=dict)


def restore(path, domain):
    """Read a checkpoint back: on its rank count each rank takes back its own rows, the cuts and what its
    neighbour list was built from, so the run goes on bit for bit; on another count the rows are spread evenly,
    re-cut and marked for migration."""
    attrs = hdf5io.read_attrs(path)
    counts = np.asarray(attrs["rank_counts"])
    same_ranks = len(counts) == domain.size
    if same_ranks:
        lo = int(counts[: domain.rank].sum())
        hi = lo + int(counts[domain.rank])
    else:
        lo, hi = np.linspace(0, counts.sum(), domain.size + 1).astype(np.int64)[domain.rank : domain.rank + 2]
    particles = ParticleSet(hi - lo)
    # a checkpoint from before a field was added lacks it: add_owned starts it at zero
    particles.add_owned(**hdf5io.read_fields(path, list(CHECKPOINT_FIELDS), slice(int(lo), int(hi)), missing_ok=True))
    listed = {}
    if same_ranks:
        domain.set_cuts(attrs["cuts"])
        must_migrate = bool(attrs["must_migrate"])
        if "listed_time" in attrs:
            listed = {**hdf5io.read_fields(path, ["listed_x", "listed_y"], slice(int(lo), int(hi))),
                      "listed_time": float(attrs["listed_time"])}
    else:
        domain.balance_cuts(particles.owned("x"), particles.owned("kind"))
        must_migrate = True
    first = domain.rank == 0
    return RunState(particles, record_from(RunCounters, attrs, first), record_from(ParticleLedger, attrs, first),
                    json.loads(attrs["plugins"]), must_migrate, listed)
