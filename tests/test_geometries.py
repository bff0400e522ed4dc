"""The geometry declarations: the schema, the checks, the domain box and the description come from each type's own."""
import dataclasses

import numpy as np
import pytest
from helpers import small_flume, tank_case

from parsph import geometry
from parsph.config import GEOMETRY, CaseError
from parsph.formulas import tait_coefficient, tait_density
from parsph.geometries import GEOMETRIES
from parsph.geometries.base import no_girder
from parsph.geometries.tank import TANK
from parsph.particles import FLUID, WALL
from parsph.plugins import build_outputs, find
from parsph.walls import Walls


def description_of(case):
    return geometry.describe(case, Walls(geometry.build(case).segments, case.sph.spacing).bodies)


def test_each_geometry_s_table_is_its_type_then_the_keys_it_declares():
    assert set(GEOMETRY) == set(GEOMETRIES) == {"tank", "flume"}
    for name, kind in GEOMETRIES.items():
        assert list(GEOMETRY[name]) == ["type", *(k.name for k in kind.keys)]
        assert GEOMETRY[name]["type"].choices == tuple(GEOMETRIES)
    assert GEOMETRY["tank"]["girder"].default is False and GEOMETRY["flume"]["girder"].default is True


def test_the_description_names_the_bodies_the_girder_and_the_kinds():
    plain = description_of(tank_case())
    assert plain == {"type": "tank", "extent": [0.0, 0.2, 0.0, 0.15], "bodies": ["walls"], "girder_box": None,
                     "loaded_body": None, "kinds": {"water": 0, "wall": 1, "ghost": 2}}
    with_girder = description_of(tank_case(geometry={"girder": True, "girder_x": 0.05, "girder_width": 0.1,
                                                     "girder_depth": 0.03, "girder_bottom": 0.11}))
    assert with_girder["bodies"] == ["walls", "girder"] and with_girder["loaded_body"] == "girder"
    assert with_girder["girder_box"] == pytest.approx([0.05, 0.15, 0.11, 0.14])
    flume = description_of(small_flume())
    assert flume["bodies"] == ["walls", "gate", "girder"] and flume["extent"] == [-0.4, 1.0, 0.0, 0.3]


def test_the_domain_box_is_the_extent_widened_by_the_ghosts_reach_open_at_the_flume_s_end():
    for case in (tank_case(), small_flume()):
        margin = 2.0 * case.smoothing_length * (1.0 + case.sph.ghost_kappa)
        x_min, x_max, y_min, y_max = description_of(case)["extent"]
        right = x_max if case.geometry.type == "flume" else x_max + margin
        assert geometry.domain_box(case) == (x_min - margin, right, y_min - margin, y_max + margin)


def test_the_girder_checks_are_the_geometry_s_with_its_bed_and_walls():
    with pytest.raises(CaseError, match=r"the girder \[0.15, 0.25\] m lies outside the bed \[0.0, 0.2\]"):
        tank_case(geometry={"girder": True, "girder_x": 0.15, "girder_width": 0.1})
    with pytest.raises(CaseError, match=r"girder_bottom = 0.3: the girder's top is above the walls \(0.3 m\)"):
        small_flume(geometry={"girder_bottom": 0.3})


def test_the_forces_output_and_the_girder_follow_the_declaration(tmp_path, monkeypatch):
    case = tank_case(geometry={"girder": True, "girder_x": 0.05, "girder_width": 0.1, "girder_depth": 0.03,
                               "girder_bottom": 0.11})
    assert find(build_outputs(case, tmp_path, hdf5_mode="gather"), "forces").body == "girder"
    monkeypatch.setitem(GEOMETRIES, "tank", dataclasses.replace(TANK, girder_box=no_girder, loaded_body=no_girder))
    assert find(build_outputs(case, tmp_path, hdf5_mode="gather"), "forces") is None
    assert description_of(case)["girder_box"] is None and description_of(case)["loaded_body"] is None


@pytest.mark.parametrize("particle_mass", ["rho0", "initial_density"])
def test_the_start_s_water_mass_is_rho0_or_its_own_density_times_its_lattice_cell(particle_mass):
    case = small_flume(sph={"particle_mass": particle_mass})
    geo = geometry.build(case)
    walls = Walls(geo.segments, case.sph.spacing)
    rho0, g, dx = case.fluid.rho0, case.fluid.gravity, case.sph.spacing
    b_eos = tait_coefficient(rho0, g, case.eos_height, case.fluid.gamma)
    start = geometry.initial_particles(case, geo, walls, b_eos)
    kind, y, rho, m = (start.owned(name) for name in ("kind", "y", "rho", "m"))
    water = kind == FLUID
    depth = geo.surface_height - y[water]
    assert rho[water] == pytest.approx(tait_density(rho0 * g * depth, rho0, b_eos, case.fluid.gamma), rel=1e-12)
    expected = rho[water] if particle_mass == "initial_density" else np.full(np.count_nonzero(water), rho0)
    assert m[water] == pytest.approx(expected * dx * dx, rel=1e-12)
    # the bed's water is the densest, 0.5 % above rho0 under the reservoir's 0.15 m: B = 200 rho0 g H / gamma
    assert rho[water].max() / rho0 - 1.0 == pytest.approx(depth.max() / (200.0 * case.eos_height), rel=0.05)
    assert np.all(m[kind == WALL] == rho0 * dx * dx)
