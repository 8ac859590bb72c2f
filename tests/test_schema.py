"""Model file loader: the shipped file loads; malformed files give errors naming file, key and fix."""
from __future__ import annotations

import copy

import pytest
import yaml

from colloc_balance.model.schema import ModelFileError, load_model, model_from_dict, text_digest

from conftest import SHIPPED_MODEL


@pytest.fixture(scope="module")
def doc():
    return yaml.safe_load(SHIPPED_MODEL.read_text())


def test_shipped_model_loads(model):
    assert model.coordinates == ("ankle_dorsiflexion", "knee_flexion", "hip_flexion")
    assert model.n_muscles == 46
    assert model.total_mass_kg == pytest.approx(75.1646, abs=1e-4)  # gait2392 total mass (formulation section 3)
    assert model.contact.heel_x_m < 0 < model.contact.toe_x_m


def _bad(doc, mutate, key_fragment, expected_fragment, tmp_path):
    d = copy.deepcopy(doc)
    mutate(d)
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(d))
    with pytest.raises(ModelFileError) as exc:
        load_model(f)
    msg = str(exc.value)
    assert str(f) in msg and key_fragment in msg and expected_fragment in msg, msg


@pytest.mark.parametrize("mutate,key,expected", [
    (lambda d: d["bodies"][1].pop("mass_kg"), "bodies[1].mass_kg", "present"),
    (lambda d: d["bodies"][0].__setitem__("mass_kg", -1.0), "bodies[0].mass_kg", "> 0"),
    (lambda d: d["bodies"][0].__setitem__("com_m", [0, 0]), "bodies[0].com_m", "list of 3 numbers"),
    (lambda d: d["joints"][0].__setitem__("parent", "nowhere"), "joints[0].parent", "name of a body"),
    (lambda d: d["joints"][1].__setitem__("axis", [0, 0, 2]), "joints[1].axis", "unit vector"),
    (lambda d: d["joints"][2].__setitem__("default_rad", 9.0), "joints[2].default_rad", "inside range_rad"),
    (lambda d: d["joints"][0].__setitem__("type", "ball"), "joints[0].type", "revolute"),
    (lambda d: d["muscles"][3].__setitem__("coordinates", ["elbow"]), "muscles[3].coordinates", "coordinate names"),
    (lambda d: d["muscles"][0]["path"]["exponents"].pop(), "muscles[0].path.exponents", "exponent lists"),
    (lambda d: d["muscles"][5].__setitem__("optimal_fiber_length_m", "long"), "muscles[5].optimal_fiber_length_m",
     "finite number"),
    (lambda d: d["contact"].__setitem__("toe_x_m", -1.0), "contact.toe_x_m", "> heel_x_m"),
    (lambda d: d.__setitem__("format", "other/2"), "format", "colloc_balance.model/1"),
    (lambda d: d["passive_moments"]["coordinates"][0].__setitem__("coordinate", "x"),
     "passive_moments.coordinates[0].coordinate", "joint coordinates"),
    (lambda d: d["muscle_model"].__setitem__("activation_time_constant_s", 0), "muscle_model.activation_time",
     "> 0"),
])
def test_malformed_model_errors(doc, tmp_path, mutate, key, expected):
    _bad(doc, mutate, key, expected, tmp_path)


def test_joint_order_must_be_root_first(doc, tmp_path):
    _bad(doc, lambda d: d["joints"].reverse(), "joints[0].parent", "reached from the root", tmp_path)


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ModelFileError, match="no such file"):
        load_model(tmp_path / "absent.yaml")
    f = tmp_path / "broken.yaml"
    f.write_text("bodies: [1, 2\n")
    with pytest.raises(ModelFileError, match="valid YAML"):
        load_model(f)


def test_model_from_dict_reads_what_the_file_loader_reads(doc):
    text = SHIPPED_MODEL.read_text()
    m = model_from_dict(doc, SHIPPED_MODEL.resolve(), text_digest(text))
    assert m == load_model(SHIPPED_MODEL)  # every field, the muscles' paths and the contact included
    assert [b.name for b in m.bodies] == ["foot", "tibia", "femur", "hat"]
    d = copy.deepcopy(doc)
    d["muscles"][0]["max_isometric_force_N"] *= 2
    changed = model_from_dict(d, SHIPPED_MODEL.resolve(), text_digest(text))
    assert changed.muscles[0].max_isometric_force_N == 2 * m.muscles[0].max_isometric_force_N
    assert changed.muscles[1:] == m.muscles[1:] and changed.bodies == m.bodies
