"""SimObject validation (bad meshes name the file) and SimConfig fingerprints."""

import dataclasses

import numpy as np
import pytest
import trimesh

from grasp_bench.bench.core.errors import GraspBenchError
from grasp_bench.sim import InvalidMeshError, SimConfig, SimObject
from grasp_bench.sim.config import FINGER_COLLISIONS, OBJECT_COLLISIONS


def test_invalid_mesh_error_is_a_grasp_bench_error():
    assert issubclass(InvalidMeshError, GraspBenchError)


@pytest.mark.parametrize(
    ("vertices", "faces", "message"),
    [
        (np.zeros((0, 3)), np.zeros((0, 3), dtype=int), "empty"),
        ([[0, 0, 0], [0.05, 0, 0], [np.nan, 0.05, 0], [0, 0, 0.05]],
         [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]], "NaN"),
        ([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0]], [[0, 1, 2], [1, 3, 2]],
         "zero volume"),
    ],
)
def test_bad_meshes_raise_clear_errors(vertices, faces, message):
    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, int), process=False)
    with pytest.raises(InvalidMeshError, match=message):
        SimObject.from_mesh(mesh, name="bad.obj")


def test_absurd_scale_names_the_file(tmp_path):
    path = tmp_path / "huge.obj"
    trimesh.creation.box((1.0, 1.0, 1.0)).export(path)
    with pytest.raises(InvalidMeshError, match="huge.obj.*extent"):
        SimObject.from_mesh(path, scale=100.0)


def test_missing_and_unreadable_files_name_the_file(tmp_path):
    with pytest.raises(InvalidMeshError, match="nope.obj"):
        SimObject.from_mesh(tmp_path / "nope.obj")
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"\x00\x01 not a mesh")
    with pytest.raises(InvalidMeshError, match="junk.stl"):
        SimObject.from_mesh(junk)


def test_mass_defaults_to_density_times_volume_and_caller_values_win():
    mesh = trimesh.creation.box((0.1, 0.1, 0.1))
    assert np.isclose(SimObject.from_mesh(mesh).mass, 150.0 * 1e-3)
    obj = SimObject.from_mesh(mesh, mass=0.2, friction=0.7)
    assert (obj.mass, obj.friction) == (0.2, 0.7)
    np.testing.assert_allclose(np.diag(obj.inertia), 0.2 * 0.02 / 12, rtol=1e-9)


def test_open_mesh_uses_its_hull_for_mass_properties():
    mesh = trimesh.creation.box((0.1, 0.1, 0.1))
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)
    assert not mesh.is_watertight
    assert np.isclose(SimObject.from_mesh(mesh).mass, 150.0 * 1e-3)


def test_mug_mass_properties_match_the_h5(mug):
    assert np.isclose(mug.obj.mass, 0.0130879738)
    np.testing.assert_allclose(mug.obj.com, [6.8594e-06, -2.12206e-03, 9.38568e-02], atol=1e-7)


_BOUNDED = {"pad_half_width": 0.0105, "pad_length": 0.03, "coacd_threshold": 0.1,
            "decimation_max_distance": 0.003}


def test_fingerprint_is_stable_and_tracks_every_field():
    config = SimConfig()
    assert config.fingerprint() == SimConfig().fingerprint()
    assert len(config.fingerprint()) == 64
    assert SimConfig.from_dict(config.to_dict()) == config
    for field in dataclasses.fields(SimConfig):
        value = getattr(config, field.name)
        if value is None:  # an optional setting switched on
            changed = config.replace(**{field.name: 0.5})
        elif isinstance(value, bool):
            changed = config.replace(**{field.name: not value})
        elif isinstance(value, tuple):
            changed = config.replace(**{field.name: (0.0, 0.0, -9.81)})
        elif isinstance(value, str):  # a choice: any other allowed value
            choices = {"object_collision": OBJECT_COLLISIONS,
                       "finger_collision": FINGER_COLLISIONS}[field.name]
            changed = config.replace(**{field.name: next(c for c in choices if c != value)})
        elif field.name in _BOUNDED:  # a size with a small upper bound
            changed = config.replace(**{field.name: _BOUNDED[field.name]})
        else:
            changed = config.replace(**{field.name: value * 2 + 1})
        assert changed.fingerprint() != config.fingerprint(), field.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.time_step = 0.1  # type: ignore[misc]


def test_config_validates_and_scales_force_with_mass():
    with pytest.raises(ValueError, match="time_step"):
        SimConfig(time_step=0.0)
    config = SimConfig(finger_force_per_kg=100.0, finger_force_min=1.0, finger_force_max=50.0,
                       simulated_mass=None)
    assert config.finger_force(0.1) == pytest.approx(10.0)
    assert config.finger_force(0.001) == 1.0 and config.finger_force(10.0) == 50.0
    normalised = config.replace(simulated_mass=0.05)  # every object gripped as a 50 g one
    assert normalised.finger_force(0.001) == normalised.finger_force(1.0) == pytest.approx(5.0)
    inertial = normalised.replace(grip_gyration_radius=0.05)
    assert inertial.finger_force(0.01, 0.03) == pytest.approx(5.0)  # below r0: unchanged
    assert inertial.finger_force(0.01, 0.1) == pytest.approx(20.0)  # (0.1 / 0.05)^2 = 4x
