"""The registry of the main loop's outputs: each plugin by name, the outputs it needs, and how a case builds it."""
from __future__ import annotations

import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from .gauges import Gauges
from .geometries import geometry_type
from .outputs import (BodyForces, Checkpoint, CSVSeries, DiagnosticsCSV, ParticleOutput, Plugin, Progress, RunRecord,
                      SeriesHDF5)

AFTER_ALL = "*"
REGISTRY = {}


def output(name: str, after: Iterable[str] | str = ()) -> Callable:
    """Register `factory(case, out_dir, options, needs) -> Plugin or None` as the output called `name`.

    Plugins act after a step in the order they were registered. `after` names the outputs this one needs,
    which must be registered before it; `needs` hands the factory those of them the case has. AFTER_ALL
    makes an output act after every other and hands it all of them (the checkpoint records their state).
    `options` holds the run's choices that are not in the case file (hdf5_mode, quiet).
    """
    def register(factory):
        if name in REGISTRY:
            raise ValueError(f"output {name!r} is registered twice")
        unknown = [n for n in after if n != AFTER_ALL and n not in REGISTRY]
        if unknown:
            raise ValueError(f"output {name!r} needs {', '.join(unknown)}, not registered before it")
        REGISTRY[name] = (factory, tuple(after))
        return factory
    return register


def build_outputs(case, out_dir: str | Path, **options) -> list[Plugin]:
    """The plugins of a run: each registered output the case asks for, in registration order, those declared
    AFTER_ALL last."""
    built = {}
    ordered = sorted(REGISTRY.items(), key=lambda item: AFTER_ALL in item[1][1])  # stable: keeps the order
    for name, (factory, after) in ordered:
        needs = dict(built) if AFTER_ALL in after else {n: built[n] for n in after if n in built}
        plugin = factory(case, Path(out_dir), options, needs)
        if plugin is not None:
            if plugin.name != name:
                raise ValueError(f"output {name!r} built a plugin named {plugin.name!r}")
            built[name] = plugin
    return list(built.values())


def find(plugins: Iterable[Plugin], name: str) -> Plugin | None:
    """The plugin called `name` among `plugins`, or None."""
    return next((p for p in plugins if p.name == name), None)


@output("run_record")
def _run_record(case, out_dir, options, needs):
    return RunRecord(out_dir, {"hdf5_mode": options["hdf5_mode"]})


@output("diagnostics")
def _diagnostics(case, out_dir, options, needs):
    return DiagnosticsCSV(out_dir, case.output.diagnostics_interval)


@output("forces")
def _forces(case, out_dir, options, needs):
    # the geometry's default load output: the forces on its girder, when it has one
    body = geometry_type(case).loaded_body(case.geometry)
    o = case.output
    return BodyForces(out_dir, body, o.forces_interval, o.average_window, case.geometry.span) if body else None


@output("gauges", after=("forces",))
def _gauges(case, out_dir, options, needs):
    return Gauges(out_dir, case.gauges, needs.get("forces")) if case.gauges else None


@output("particles")
def _particles(case, out_dir, options, needs):
    o = case.output
    return ParticleOutput(out_dir, o.particles_interval, options["hdf5_mode"], o.vtk) if o.particles_interval else None


@output("series", after=("diagnostics", "forces", "gauges"))
def _series(case, out_dir, options, needs):
    return SeriesHDF5(out_dir, [p for p in needs.values() if isinstance(p, CSVSeries)],
                      case.output.particles_interval or case.time.end_time)


@output("progress")
def _progress(case, out_dir, options, needs):
    show = case.output.progress and not options.get("quiet", False)
    return Progress(case.time.end_time, terminal=sys.stderr.isatty()) if show else None


@output("checkpoint", after=AFTER_ALL)
def _checkpoint(case, out_dir, options, needs):
    o = case.output
    return Checkpoint(out_dir, o.checkpoint_interval, o.checkpoint_minutes, o.checkpoint_keep, options["hdf5_mode"],
                      list(needs.values()))
