"""Small cases built in memory for the tests."""
import copy

from parsph.config import validate

MARTIN_MOYCE_A = 0.05715  # m, column width a of Martin & Moyce (1952), n^2 = 2

TANK = {
    "case": {"name": "test"},
    "geometry": {"type": "tank", "length": 0.2, "wall_height": 0.15, "water_length": 0.2, "water_height": 0.1},
    "sph": {"spacing": 0.005},
    "time": {"end_time": 0.1},
    "output": {"progress": False},
}

SMALL_FLUME = {
    "case": {"name": "small_flume"},
    "geometry": {"type": "flume", "tank_length": 0.4, "tank_wall_height": 0.3, "water_height": 0.15,
                 "flume_length": 1.0, "gate_height": 0.25, "gate_removal_height": 0.3, "girder_x": 0.4,
                 "girder_width": 0.05, "girder_depth": 0.03, "girder_bottom": 0.02, "span": 0.1},
    "sph": {"spacing": 0.005},
    "time": {"end_time": 0.7},
    "output": {"progress": False},
}


def merged(base, **sections):
    """A copy of a raw case with the given section tables merged over it."""
    raw = copy.deepcopy(base)
    for section, values in sections.items():
        raw.setdefault(section, {}).update(values)
    return raw


def tank_case(**sections):
    """A closed tank case; keyword arguments are section tables merged over the defaults."""
    return validate(merged(TANK, **sections))


def small_flume(**sections):
    """A scaled-down flume (reservoir 0.4 m x 0.15 m, gate, 1 m dry bed, girder at 0.4 m), for the CI."""
    return validate(merged(SMALL_FLUME, **sections))


def martin_moyce_case(columns, **sph):
    """The Martin & Moyce column (a wide, 2a high) in a long tank, `columns` particles across a."""
    a = MARTIN_MOYCE_A
    return tank_case(geometry={"length": 8 * a, "wall_height": 3 * a, "water_length": a, "water_height": 2 * a},
                     sph={"spacing": a / columns, **sph}, time={"end_time": 3.4 / (2 * 9.81 / a) ** 0.5})
