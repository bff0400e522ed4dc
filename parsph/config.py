"""The case file: a TOML schema with units and defaults, parsed into frozen, validated section objects."""
import dataclasses
import functools
import math
import operator
import re
import tomllib
from collections.abc import Sequence
from pathlib import Path

from .geometries import GEOMETRIES, geometry_type
from .schema import REQUIRED, CaseError, Key, key_table

# shifting_coefficient's default for each shifting_speed: the two give about the same displacement in a 2-3 m/s bore
SHIFTING_COEFFICIENTS = {"sound_speed": 0.2, "particle_speed": 2.0}

SCHEMA = {
    "case": key_table(
        Key("name", str, REQUIRED, "", "short name of the case, used in output file names"),
        Key("description", str, "", "", "free text kept with the results"),
    ),
    "fluid": key_table(
        Key("rho0", float, 1000.0, "kg/m^3", "reference density of water", positive=True),
        Key("gamma", float, 7.0, "-", "exponent of the Tait equation of state (9)", positive=True),
        Key("viscosity", float, 1.0e-3, "Pa s", "dynamic viscosity mu in the strain-rate term (11)", non_negative=True),
        Key("gravity", float, 9.81, "m/s^2", "gravitational acceleration (acts in -y)", non_negative=True),
        Key("eos_height", float, 0.0, "m", "H in B = 200 rho0 g H / gamma; 0 means the initial water depth",
            non_negative=True),
    ),
    "sph": key_table(
        Key("spacing", float, REQUIRED, "m", "initial particle spacing dx (= r0 of the wall force)", positive=True),
        Key("h_over_dx", float, 1.0, "-", "smoothing length over spacing; the paper's reading is 1.0", positive=True),
        Key("alpha", float, 0.01, "-", "artificial viscosity alpha of (12)", non_negative=True),
        Key("beta", float, 0.0, "-", "artificial viscosity beta of (12)", non_negative=True),
        Key("xsph_eps", float, 0.01, "-", "XSPH coefficient eps of (13) (with xsph_rule = 'scaled': its value at "
            "xsph_reference_h and xsph_reference_dt)", non_negative=True),
        Key("xsph", str, "velocity", "", "form of XSPH (13): 'velocity', the paper's, each step the smoothed velocity "
            "replaces the water's velocity; 'position', Monaghan's, it only moves the particle",
            choices=("velocity", "position")),
        Key("xsph_rule", str, "scaled", "", "'scaled': xsph_eps applied as xsph_eps (dt / xsph_reference_dt) "
            "(xsph_reference_h / h)^2 in each step of the velocity form, which keeps the velocity smoothing's "
            "diffusivity eps h^2 / dt of the reference (at the paper's 2.5 mm and 1e-5 s exactly its eps); "
            "'literal': xsph_eps applied each step as given, which needs a fixed dt (README, XSPH)",
            choices=("scaled", "literal")),
        Key("xsph_reference_h", float, 0.0025, "m", "smoothing length the scaled xsph_eps belongs to (the paper's, "
            "Table 1)", positive=True),
        Key("xsph_reference_dt", float, 1.0e-5, "s", "time step the scaled xsph_eps belongs to (the paper's, Table 1)",
            positive=True),
        Key("initial_jitter", float, 0.0, "-", "displace each water particle's start by a uniform random amount up "
            "to this fraction of a spacing in x and y (seeded by jitter_seed): runs that differ by round-off, for "
            "spread studies", non_negative=True),
        Key("jitter_seed", int, 0, "-", "seed of initial_jitter's random numbers", non_negative=True),
        Key("packing_iterations", int, 0, "-", "before t = 0, shift the start's water this many times at rest "
            "(the shifting's rule, no time passing, the start's density reset at each new height), so that a "
            "slightly jittered start takes the disordered order the shifting leads to: shifted at c0 (shifting_speed "
            "= 'sound_speed') a square lattice rearranges all at once in the run, and the still water rings "
            "(README, Schemes); needs "
            "initial_jitter, since a lattice whose volumes tile the water does not move", non_negative=True),
        Key("scheme", str, "paper", "", "'paper': the paper's method, every key below at its default; 'modern': "
            "density_diffusion = 'fourtakas', wall_layout = 'surface_fitted', shifting = 'fickian', "
            "gradient_correction = 'renormalised', particle_mass = 'initial_density', shifting_speed = "
            "'particle_speed' and viscous_strain = 'current' unless the case sets them (README, Schemes)",
            choices=("paper", "modern")),
        Key("density_diffusion", str, "none", "", "a diffusion term in the continuity equation (5), delta h c0 "
            "times a Laplacian of the density over the water neighbours: 'none', the paper's; 'molteni' (Molteni & "
            "Colagrossi 2009); 'fourtakas', the same with each particle's hydrostatic density below the initial "
            "surface taken out first (Fourtakas et al. 2019), so a hydrostatic column feels none",
            choices=("none", "molteni", "fourtakas")),
        Key("density_diffusion_delta", float, 0.1, "-", "delta of the density diffusion term", non_negative=True),
        Key("ghost_kappa", float, 2.0, "-", "ghosts mirror water within kappa*h of a wall", positive=True),
        Key("ghost_pressure", str, "mirror", "", "a ghost's pressure: 'mirror', its parent's (the paper's); "
            "'hydrostatic', its parent's plus rho g times the parent's height above the ghost, the pressure "
            "gradient of still water across the wall", choices=("mirror", "hydrostatic")),
        Key("wall_layout", str, "paper", "", "'paper': virtual particles on the wall surface, water from one "
            "spacing off it; 'surface_fitted': virtual particles half a spacing inside the solid, water from half a "
            "spacing off the surface, so the water's volume ends on the surface (README, Validation)",
            choices=("paper", "surface_fitted")),
        Key("repulsion_strength", float, 0.0, "m^2/s^2", "D of the wall force (15); 0 means 5 g H",
            non_negative=True),
        Key("repulsion_n1", int, 12, "-", "exponent n1 of the wall force (15)", positive=True),
        Key("repulsion_n2", int, 4, "-", "exponent n2 of the wall force (15)", positive=True),
        Key("shifting", str, "none", "", "particle shifting: 'none', the paper's; 'fickian', each step a water "
            "particle also moves by -shifting_coefficient h U dt grad C down the gradient of its particle "
            "concentration C = sum_j V_j W_ij (Fickian shifting, Lind et al. 2012; U from shifting_speed), at most "
            "a tenth of a spacing, and only where C is at least shifting_concentration (README, Schemes)",
            choices=("none", "fickian")),
        Key("shifting_speed", str, "sound_speed", "", "the speed U of the shifting's displacement "
            "shifting_coefficient h U dt |grad C| per step: 'sound_speed', c0 for every particle (the displacement "
            "scale of Sun et al. 2017), which keeps rearranging still water: its start's square lattice buckles "
            "and the water rings; 'particle_speed', the particle's own |v| (Skillen et al. 2013), which leaves "
            "still water as it lies and shifts a bore about as much (README, Schemes)",
            choices=("sound_speed", "particle_speed")),
        Key("shifting_coefficient", float, 0.0, "-", "the shifting's displacement per step over h U dt |grad C|; "
            "0 means the speed's own: 0.2 with U = c0 (Sun et al. 2017: 2 Ma at Ma = 0.1), 2 with the particle's "
            "speed (Skillen et al. 2013, who give 1 to 6)", non_negative=True),
        Key("shifting_concentration", float, 0.98, "-", "no shifting where the particle concentration C = "
            "sum_j V_j W_ij (with the particle's own term) is below this: C is 1 inside the water, about 1/2 on a "
            "free surface and below 1 wherever the kernel is cut off by air or the particles stand sparser than "
            "their volumes, where a shift would swell the water (README, Schemes)", non_negative=True),
        Key("gradient_correction", str, "none", "", "'none': the kernel gradient as it is, the paper's; "
            "'renormalised': the momentum equation's kernel gradient corrected at each end of a pair by the inverse "
            "of that particle's first moment M = sum_j V_j (x_j - x_i) grad_i W_ij (Bonet & Lok 1999), each end's "
            "pressure taking the other end's correction, so a linear pressure field's gradient comes out exact "
            "whatever the particles' arrangement and the pair forces stay opposite; faded out where the support is "
            "cut off (det M from 0.8 down to 0.6: a free surface) (README, Schemes)",
            choices=("none", "renormalised")),
        Key("viscous_strain", str, "previous", "", "the strain rate the viscous stress of (11) takes: 'previous', the "
            "one the last force evaluation left, so that one walk over the pairs gives the density rate, the strain "
            "rate, the XSPH sum and the accelerations (DualSPHysics likewise takes its viscous stress from the "
            "interaction before); 'current', this evaluation's, from a first walk over the pairs before a second "
            "gives the accelerations, which the renormalised gradient needs for its correction (README, Schemes)",
            choices=("previous", "current")),
        Key("initial_pressure", str, "hydrostatic", "", "initial water state: 'hydrostatic' density or 'uniform' rho0",
            choices=("hydrostatic", "uniform")),
        Key("particle_mass", str, "rho0", "", "each water particle's mass: 'rho0' dx^2 (the paper's), or "
            "'initial_density' dx^2, its starting density times its lattice cell, so that the volumes m / rho tile "
            "the water as laid out: with the hydrostatic start's density growing downward, rho0 dx^2 leaves the "
            "volumes shrinking with depth, an inconsistency of the order of the artificial compressibility "
            "g (H - y) / c0^2 (0.5 % at the bed) that the still tank's pressure and the shifting both read (README, "
            "Schemes)",
            choices=("rho0", "initial_density")),
    ),
    "time": key_table(
        Key("end_time", float, REQUIRED, "s", "simulated time to reach", positive=True),
        Key("dt", (float, str), "adaptive", "s", "fixed time step, or 'adaptive' from the CFL and force bounds"),
        Key("courant", float, 0.2, "-", "C_cour of the CFL bound (17), dt <= C h / c", positive=True),
        Key("force_factor", float, 0.25, "-", "adaptive dt also keeps dt <= factor sqrt(h / |a|max)", positive=True),
    ),
    "parallel": key_table(
        Key("rebalance_interval", int, 100, "steps", "re-cut the slabs for equal work every this many steps; 0: never",
            non_negative=True),
        Key("balance", str, "particles", "", "what a re-cut evens out: 'particles', the water each rank holds "
            "(the cuts follow from the particles alone, so a run and its restarts repeat bit for bit); 'measured', "
            "the time, each rank's water in proportion to the rate it worked at over the last re-cuts (water rows per "
            "second busy outside communication), which follows a core that runs slower and a slab that costs more a "
            "particle, with cuts that depend on the timings: runs then agree to round-off, not bit for bit (README, "
            "Running on a cluster)",
            choices=("particles", "measured")),
        Key("cuts", list, [], "m", "fixed slab cuts in x (ranks - 1 values, none below the one before; two equal "
            "values leave a rank empty) instead of balanced ones", ascending=True),
        Key("strain_halo", str, "exchange", "", "with [sph] viscous_strain = 'current', how pass 2 gets the halo's "
            "strain-rate tensors: 'exchange' (a second halo exchange after pass 1) or 'wide' (a halo of 4h computed "
            "through pass 1 by each rank)",
            choices=("exchange", "wide")),
        Key("neighbour_skin", float, 0.2, "dx", "keep each particle's candidate neighbours (within the kernel's "
            "reach plus this skin) over the steps until some particle has moved half the skin, with the halo and "
            "ghost rows held between the rebuilds: the same pairs, summed in another order; 0: list the neighbours "
            "afresh every step. 0.2 stays below a square lattice's next shell at h = dx (sqrt 5 dx against 2 dx) "
            "(docs/method.md, sections 3 and 8.2; docs/performance.md, session 17)", non_negative=True),
        Key("check_interval", int, 0, "steps", "debug: check the global particle count and id checksum every "
            "this many steps; 0: never", non_negative=True),
    ),
    "output": key_table(
        Key("diagnostics_interval", float, 0.001, "s", "simulated time between rows of diagnostics.csv", positive=True),
        Key("forces_interval", float, 0.001, "s", "simulated time between rows of forces.csv (the load cell's rate)",
            positive=True),
        Key("average_window", float, 0.1, "s", "trailing moving-average window of the forces", positive=True),
        Key("max_speed", float, 0.0, "m/s", "a water speed above this stops the run as blown up; 0 means c0",
            non_negative=True),
        Key("front_min_neighbours", int, 4, "-", "the surge front is the largest x of water with this many neighbours",
            non_negative=True),
        Key("progress", bool, True, "", "show a progress bar on rank 0"),
        Key("particles_interval", float, 0.05, "s", "simulated time between particle files (HDF5, and VTK for "
            "ParaView); 0: none", non_negative=True),
        Key("hdf5_mode", str, "auto", "", "how ranks write particle files: 'mpio' (collective, needs h5py built "
            "against MPI HDF5), 'gather' (through rank 0), or 'auto' (mpio when possible)",
            choices=("auto", "mpio", "gather")),
        Key("vtk", bool, True, "", "also write VTK files at each particle file, every rank its piece and rank 0 a "
            ".pvtp listing them, and the particles.pvd / walls.pvd series (else `parsph export RUN_DIR` makes them "
            "later)"),
        Key("checkpoint_interval", int, 0, "steps", "write a checkpoint every this many steps; 0: never (a "
            "checkpoint is always written on SIGTERM or SIGINT)", non_negative=True),
        Key("checkpoint_minutes", float, 0.0, "min", "write a checkpoint every this many minutes of wall time; "
            "0: never", non_negative=True),
        Key("checkpoint_keep", int, 2, "-", "how many of the newest checkpoints to keep", positive=True),
    ),
}


# the [geometry] table of each type: its `type`, then the keys its declaration in parsph.geometries lists
GEOMETRY = {
    name: key_table(Key("type", str, REQUIRED, "", f"geometry builder: {' or '.join(map(repr, GEOMETRIES))}",
                        choices=tuple(GEOMETRIES)), *kind.keys)
    for name, kind in GEOMETRIES.items()
}


_GAUGE_NAME = Key("name", str, REQUIRED, "", "the gauge's name in the gauges.csv headers (letters, digits, _)")
_GAUGE_INTERVAL = Key("interval", float, 0.001, "s", "simulated time between readings", positive=True)
_WALL_RULE = "a point within a quarter spacing of a wall samples half a spacing off it, on the water side"

GAUGES = {
    "pressure": key_table(
        _GAUGE_NAME, Key("kind", str, REQUIRED, "", "'pressure': SPH-interpolated p at a point"),
        Key("position", list, REQUIRED, "m", f"(x, y) of the probe; {_WALL_RULE}", size=2), _GAUGE_INTERVAL),
    "velocity": key_table(
        _GAUGE_NAME, Key("kind", str, REQUIRED, "", "'velocity': SPH-interpolated (vx, vy) at a point"),
        Key("position", list, REQUIRED, "m", f"(x, y) of the meter; {_WALL_RULE}", size=2), _GAUGE_INTERVAL),
    "level": key_table(
        _GAUGE_NAME, Key("kind", str, REQUIRED, "", "'level': free-surface elevation on a vertical line"),
        Key("position", float, REQUIRED, "m", "x of the gauge's vertical line"), _GAUGE_INTERVAL),
    "pressure_array": key_table(
        _GAUGE_NAME, Key("kind", str, REQUIRED, "", "'pressure_array': pressure probes evenly spaced on a line"),
        Key("start", list, REQUIRED, "m", f"(x, y) of the first probe; {_WALL_RULE}", size=2),
        Key("end", list, REQUIRED, "m", "(x, y) of the last probe", size=2),
        Key("count", int, REQUIRED, "-", "number of probes from start to end, both included (at least 2)",
            positive=True),
        _GAUGE_INTERVAL),
}


def _section_class(section, keys):
    """A frozen dataclass with one field per key, annotated with the key's type (a tuple of types: their union)."""
    fields = [(name, key.kind if isinstance(key.kind, type) else functools.reduce(operator.or_, key.kind),
               dataclasses.field(default=None)) for name, key in keys.items()]
    return dataclasses.make_dataclass(section.capitalize(), fields, frozen=True)


SECTIONS = {section: _section_class(section, keys) for section, keys in SCHEMA.items()}
GEOMETRY_SECTIONS = {kind: _section_class(f"{kind}_geometry", keys) for kind, keys in GEOMETRY.items()}
GAUGE_SECTIONS = {kind: _section_class(f"{kind}_gauge", keys) for kind, keys in GAUGES.items()}


@dataclasses.dataclass(frozen=True)
class Case:
    """A resolved case: one frozen object per section, every default filled in."""

    source: str
    case: object
    geometry: object
    fluid: object
    sph: object
    time: object
    parallel: object
    output: object
    gauges: tuple = ()  # one resolved [[gauges]] table each, in the case file's order

    def as_dict(self) -> dict:
        sections = {s: dataclasses.asdict(getattr(self, s)) for s in ("case", "geometry", *list(SCHEMA)[1:])}
        return {**sections, "gauges": [dataclasses.asdict(g) for g in self.gauges]}

    @property
    def eos_height(self) -> float:
        return self.fluid.eos_height or self.geometry.water_height

    @property
    def smoothing_length(self) -> float:
        return self.sph.h_over_dx * self.sph.spacing

    @property
    def water_gap(self) -> float:
        """Distance from a wall surface to the nearest water particle at the start."""
        return self.sph.spacing if self.sph.wall_layout == "paper" else 0.5 * self.sph.spacing

    @property
    def virtual_inset(self) -> float:
        """Depth of the virtual particles inside the solid, below its surface (the ghosts' mirror line)."""
        return self.sph.spacing - self.water_gap

    @property
    def repulsion_strength(self) -> float:
        return self.sph.repulsion_strength or 5.0 * self.fluid.gravity * self.eos_height

    @property
    def shifting_coefficient(self) -> float:
        return self.sph.shifting_coefficient or SHIFTING_COEFFICIENTS[self.sph.shifting_speed]

    @property
    def sound_speed(self) -> float:
        return math.sqrt(200.0 * self.fluid.gravity * self.eos_height)

    @property
    def max_speed(self) -> float:
        return self.output.max_speed or self.sound_speed

    @property
    def fixed_dt(self) -> float | None:
        return None if self.time.dt == "adaptive" else float(self.time.dt)

    def xsph_eps_applied(self, dt: float) -> float:
        """The eps that multiplies the XSPH sum in a step of length dt (xsph_rule)."""
        s = self.sph
        # Monaghan's form moves a particle by eps times a velocity whatever the step: nothing to scale
        if s.xsph_rule == "literal" or s.xsph == "position":
            return s.xsph_eps
        return s.xsph_eps * (dt / s.xsph_reference_dt) * (s.xsph_reference_h / self.smoothing_length) ** 2


def parse_override(text):
    """'section.key=value' -> (section, key, value), the value read as a TOML literal or else a string."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise CaseError(f"--set {text!r}: expected section.key=value")
    path, raw = text.split("=", 1)
    section, key = path.strip().split(".", 1)
    if section == "gauges":
        raise CaseError(f"--set {text!r}: gauges are an array of tables; edit them in the case file")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return section, key, value


def load_case(path: str | Path, overrides: Sequence[str] = ()) -> Case:
    """Read and validate a case file; `overrides` are 'section.key=value' strings applied on top."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CaseError(f"{path}: case file not found") from None
    except IsADirectoryError:
        raise CaseError(f"{path}: is a folder, not a case file") from None
    except UnicodeDecodeError as err:
        raise CaseError(f"{path}: not UTF-8 text (TOML files must be UTF-8): byte 0x{err.object[err.start]:02x} "
                        f"at position {err.start}") from None
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"{path}: not valid TOML: {err}") from None
    for text in overrides:
        section, key, value = parse_override(text)
        raw.setdefault(section, {})[key] = value
    return validate(raw, str(path))


def _resolve_section(label, keys, given, source):
    """The values of one table (`label` names it in messages, e.g. "[sph]"), defaults filled in."""
    if not isinstance(given, dict):
        raise CaseError(f"{source}: {label} must be a table")
    for name in given:
        if name not in keys:
            raise CaseError(f"{source}: unknown key '{name}' in {label}; known: {', '.join(keys)}")
    values = {}
    for name, key in keys.items():
        if name not in given:
            if key.default is REQUIRED:
                raise CaseError(f"{source}: missing required key '{name}' in {label} ({key.doc})")
            values[name] = key.default
            continue
        value = given[name]
        problem = key.check(value)
        if problem:
            raise CaseError(f"{source}: {label} {name} = {value!r}: {problem}")
        values[name] = float(value) if key.kind is float else [float(v) for v in value] if key.kind is list else value
    return values


def _gauge_label(index, given):
    name = given.get("name") if isinstance(given, dict) else None
    return f"[[gauges]] #{index}" + (f" '{name}'" if isinstance(name, str) else "")


def _resolve_gauges(tables, source):
    """The [[gauges]] tables, each resolved against the schema of its kind; names unique and usable in headers."""
    if not isinstance(tables, list):
        raise CaseError(f"{source}: gauges must be an array of tables, [[gauges]]")
    gauges, names = [], set()
    for index, given in enumerate(tables, 1):
        label = _gauge_label(index, given)
        kind = given.get("kind") if isinstance(given, dict) else None
        if kind is None:
            raise CaseError(f"{source}: missing required key 'kind' in {label} (one of {', '.join(map(repr, GAUGES))})")
        if not isinstance(kind, str) or kind not in GAUGES:
            raise CaseError(f"{source}: {label} kind = {kind!r}: must be one of {', '.join(map(repr, GAUGES))}")
        values = _resolve_section(label, GAUGES[kind], given, source)
        if not re.fullmatch(r"\w+", values["name"], re.ASCII):
            raise CaseError(f"{source}: {label} name = {values['name']!r}: use letters, digits and _ only")
        if values["name"] in names:
            raise CaseError(f"{source}: {label} name = {values['name']!r}: another gauge has this name")
        if kind == "pressure_array" and values["count"] < 2:
            raise CaseError(f"{source}: {label} count = {values['count']}: must be >= 2")
        names.add(values["name"])
        gauges.append(GAUGE_SECTIONS[kind](**values))
    return tuple(gauges)


# what [sph] scheme sets, for the keys a case leaves out
SCHEMES = {"paper": {}, "modern": {"density_diffusion": "fourtakas", "wall_layout": "surface_fitted",
                                   "shifting": "fickian", "gradient_correction": "renormalised",
                                   "particle_mass": "initial_density", "shifting_speed": "particle_speed",
                                   "viscous_strain": "current"}}


def validate(raw: dict, source: str = "<case>") -> Case:
    """Validate a case as nested dicts (as read from TOML) and resolve its defaults."""
    sph = raw.get("sph")
    if isinstance(sph, dict) and sph.get("scheme") in SCHEMES:
        sph = {**SCHEMES[sph["scheme"]], **sph}
        raw = {**raw, "sph": sph}
    if isinstance(sph, dict) and "shifting_surface" in sph:
        # a threshold on the divergence of position, replaced by shifting_concentration the day it came: inert
        # without shifting, so the checkpoints of that code restart
        if sph.get("shifting", "none") != "none":
            raise CaseError(f"{source}: [sph] shifting_surface was replaced by shifting_concentration, a threshold on "
                            "the particle concentration (README, Schemes): remove it")
        raw = {**raw, "sph": {key: value for key, value in sph.items() if key != "shifting_surface"}}
    for section in raw:
        if section not in SCHEMA and section not in ("geometry", "gauges"):
            raise CaseError(f"{source}: unknown section [{section}]; known: geometry, {', '.join(SCHEMA)}, gauges")
    geometry = raw.get("geometry")
    if not isinstance(geometry, dict) or "type" not in geometry:
        raise CaseError(f"{source}: missing required key 'type' in [geometry] (one of {', '.join(GEOMETRY)})")
    if geometry["type"] not in GEOMETRY:
        raise CaseError(f"{source}: [geometry] type = {geometry['type']!r}: must be one of "
                        f"{', '.join(map(repr, GEOMETRY))}")
    resolved = {"geometry": GEOMETRY_SECTIONS[geometry["type"]](
        **_resolve_section("[geometry]", GEOMETRY[geometry["type"]], geometry, source))}
    for section, keys in SCHEMA.items():
        resolved[section] = SECTIONS[section](**_resolve_section(f"[{section}]", keys, raw.get(section, {}), source))
    case = Case(source=source, **resolved, gauges=_resolve_gauges(raw.get("gauges", []), source))
    _check_consistency(case, source)
    return case


def _check_consistency(case, source):
    geometry_type(case).check(case.geometry, case.sph.spacing, source)
    _check_gauges_inside(case, source)
    _check_particle_count(case, source)
    dt = case.time.dt
    if isinstance(dt, str) and dt != "adaptive":
        raise CaseError(f"{source}: [time] dt = {dt!r}: expected a number or 'adaptive'")
    if not isinstance(dt, str) and dt <= 0:
        raise CaseError(f"{source}: [time] dt = {dt!r}: must be > 0")
    _check_xsph(case, source)
    if case.sph.viscous_strain == "previous" and case.sph.gradient_correction == "renormalised":
        raise CaseError(f"{source}: [sph] viscous_strain = 'previous' with gradient_correction = 'renormalised': the "
                        "correction of a pair's far end comes from this evaluation's first walk over the pairs, so the "
                        "accelerations need a second one; set viscous_strain = 'current'")
    if case.sph.viscous_strain == "previous" and case.parallel.strain_halo == "wide":
        raise CaseError(f"{source}: [parallel] strain_halo = 'wide' with [sph] viscous_strain = 'previous': the wide "
                        "halo computes the halo's strain rate within the evaluation, which 'previous' does not read "
                        "(the halo carries the last one); set viscous_strain = 'current' or strain_halo = 'exchange'")
    if case.sph.packing_iterations and not case.sph.initial_jitter:
        raise CaseError(f"{source}: [sph] packing_iterations = {case.sph.packing_iterations} without initial_jitter: "
                        "inside a lattice whose volumes tile the water the particle concentration has no gradient, so "
                        "packing would move nothing; set initial_jitter (0.05 was measured, README, Schemes)")
    cfl = case.time.courant * case.smoothing_length / case.sound_speed
    if case.fixed_dt is not None and case.fixed_dt > cfl:
        raise CaseError(f"{source}: [time] dt = {case.fixed_dt:g} s breaks the CFL bound (17): "
                        f"dt <= C_cour h / c0 = {case.time.courant:g} x {case.smoothing_length:g} / "
                        f"{case.sound_speed:.4g} = {cfl:.4g} s")


# a velocity smoothing stronger than this per step stops being a gentle average of the neighbours (near 1 the
# particle takes its neighbours' mean velocity outright); the paper's largest is 0.010
XSPH_EPS_STEP_LIMIT = 0.25


def _check_xsph(case, source):
    """The velocity smoothing acts once per step: its rule must give a known, moderate eps at the case's dt."""
    s = case.sph
    if s.xsph == "position":
        return
    if s.xsph_rule == "literal" and case.fixed_dt is None and s.xsph_eps > 0:
        raise CaseError(f"{source}: [sph] xsph = 'velocity' with xsph_rule = 'literal' needs a fixed [time] dt: the "
                        "smoothing acts once per step, so with dt = 'adaptive' its strength per second would follow "
                        "the varying step; give dt, or set xsph_rule = 'scaled' (eps scaled with each step's dt)")
    # an adaptive step never exceeds the CFL bound at c0, so the bound gives the largest eps per step
    dt = case.fixed_dt or case.time.courant * case.smoothing_length / case.sound_speed
    if case.xsph_eps_applied(dt) > XSPH_EPS_STEP_LIMIT:
        raise CaseError(f"{source}: [sph] xsph_eps = {s.xsph_eps:g} gives {case.xsph_eps_applied(dt):.4g} per step "
                        f"at dt = {dt:.4g} s (xsph_rule = {s.xsph_rule!r}), above {XSPH_EPS_STEP_LIMIT}: the "
                        "velocity smoothing would replace the flow, not smooth it")


# bytes per particle to plan with: the benchmark's peak is 540-830 B per particle summed over ranks (README,
# Performance), and a rank holds halo and ghost rows on top of its own
BYTES_PER_PARTICLE = 1024


def estimated_particles(case: Case) -> float:
    """Water and wall particles the case's geometry and spacing would create (walls from their outline)."""
    water, walls = geometry_type(case).estimate(case.geometry)
    dx = case.sph.spacing
    return water / dx ** 2 + walls / dx


def _check_particle_count(case, source):
    """Refuse, before any allocation, a spacing whose particles could not fit a very large machine's memory."""
    count = estimated_particles(case)
    if count * BYTES_PER_PARTICLE > MAX_MEMORY_BYTES:
        raise CaseError(f"{source}: [sph] spacing = {case.sph.spacing:g} m would create about {count:.3g} particles, "
                        f"which need about {count * BYTES_PER_PARTICLE / 2 ** 40:.3g} TiB at {BYTES_PER_PARTICLE} B "
                        f"each, more than the {MAX_MEMORY_BYTES / 2 ** 40:g} TiB parsph allows a case")


# a case beyond this is a typo, not a run (a thousand nodes of 256 GiB); the run itself compares the count with
# the memory of the ranks it got (parsph.cli)
MAX_MEMORY_BYTES = 256 * 2 ** 40


def _check_gauges_inside(case, source):
    """Every gauge's points (a level gauge's x) inside the domain box, where water can be."""
    if not case.gauges:
        return
    x_min, x_max, y_min, y_max = geometry_type(case).domain_box(case)
    for index, gauge in enumerate(case.gauges, 1):
        for key in ("position", "start", "end"):
            point = getattr(gauge, key, None)
            if point is None:
                continue
            x, y = (point, None) if isinstance(point, float) else point
            if not (x_min <= x <= x_max and (y is None or y_min <= y <= y_max)):
                raise CaseError(f"{source}: {_gauge_label(index, dataclasses.asdict(gauge))} {key} = {point!r} lies "
                                f"outside the domain box x in [{x_min:.4g}, {x_max:.4g}] m, "
                                f"y in [{y_min:.4g}, {y_max:.4g}] m")
