"""Parameter schema: presets, YAML files, and rejection of bad values with a clear message."""

import math
from pathlib import Path

import pytest

from thermal_attitude.model import loader
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.coupled import Appendage, CoupledModel, Hub
from thermal_attitude.model.planar.presets import PRESETS, coupled_model

CONFIG = Path(__file__).resolve().parents[1] / "config"

# Table 1 and the Applications section of the paper, typed in independently of presets.py.
TABLE_1 = {
    "boom": {"appendage.rhoA": 0.087, "appendage.EI": 84.0, "thermal.alpha_cte": 1.69e-5, "appendage.zeta": 0.001,
             "thermal.rho": 8026.0, "thermal.k": 16.6, "thermal.c": 502.0, "thermal.absorptivity": 0.30,
             "thermal.emissivity": 0.13, "appendage.L": 7.5, "thermal.R_tube": 9.53e-3, "thermal.h_wall": 2.03e-4,
             "appendage.m_tip": 1.5, "hub.I_hub": 1250.0, "hub.R_sc": 1.0, "appendage.N_modes": 5},
    "solar_panel": {"appendage.rhoA": 1.77, "appendage.EI": 817.0, "thermal.alpha_cte": 2.3e-5,
                    "appendage.zeta": 0.001, "thermal.rho": 36.8, "thermal.k": 1.5, "thermal.c": 921.0,
                    "thermal.absorptivity": 0.79, "thermal.emissivity": 0.81, "thermal.emissivity_lower": 0.86,
                    "appendage.L": 7.5, "thermal.t_core": 9.525e-3, "thermal.t_face": 2.54e-4,
                    "appendage.m_tip": 0.0, "hub.I_hub": 1250.0, "hub.R_sc": 1.0, "appendage.N_modes": 5},
}


@pytest.mark.parametrize("name", ["boom", "solar_panel"])
def test_presets_match_table_1(name):
    p = P.validate(PRESETS[name])
    for key, value in TABLE_1[name].items():
        assert p[key] == value, key


@pytest.mark.parametrize("name", ["boom", "solar_panel"])
def test_config_file_is_the_generated_one_with_every_key(name):
    assert (CONFIG / f"{name}.yaml").read_text() == loader.config_text(name)
    assert set(P.load_yaml(CONFIG / f"{name}.yaml")[1]) == set(P.SCHEMA)


@pytest.mark.parametrize("name", ["boom", "solar_panel"])
def test_config_yaml_equals_preset(name):
    node, values = P.load_yaml(CONFIG / f"{name}.yaml")
    assert node == "/**/plant"
    preset = P.validate(PRESETS[name])
    model_keys = [k for k in preset if k.split(".")[0] in ("hub", "appendage", "thermal")]
    assert {k: values[k] for k in model_keys} == {k: preset[k] for k in model_keys}


BAD = [
    ("appendage.EI", 0.0), ("appendage.EI", -84.0), ("appendage.EI", math.nan), ("appendage.EI", math.inf),
    ("appendage.L", 0.0), ("appendage.L", -7.5), ("appendage.L", math.nan),
    ("appendage.rhoA", 0.0), ("appendage.rhoA", -1.0), ("appendage.rhoA", math.nan),
    ("appendage.N_modes", 0), ("appendage.N_modes", -3), ("appendage.N_modes", 2.5), ("appendage.N_modes", True),
    ("appendage.m_tip", -1.0), ("appendage.zeta", math.nan), ("hub.I_hub", 0.0), ("hub.I_hub", math.nan),
    # the ingredients of τ (Eq 2, Eq 24): a non-positive or NaN value would give τ <= 0 or NaN
    ("thermal.k", 0.0), ("thermal.rho", -1.0), ("thermal.c", math.nan), ("thermal.L_char", 0.0),
    ("thermal.R_tube", 0.0), ("thermal.t_core", math.nan), ("thermal.S0", -1.0),
    ("thermal.model", "plate"), ("appendage.EI", "stiff"),
]


@pytest.mark.parametrize("name,value", BAD)
def test_bad_parameter_names_itself(name, value):
    with pytest.raises(ValueError, match=rf"parameter '{name}'"):
        P.validate({name: value})


def test_unknown_parameter_rejected():
    with pytest.raises(ValueError, match="appendage.El"):
        P.validate({"appendage.El": 84.0})


@pytest.mark.parametrize("field,value,label", [
    ("EI", 0.0, "appendage.EI"), ("EI", math.nan, "appendage.EI"), ("L", -1.0, "appendage.L"),
    ("rhoA", 0.0, "appendage.rhoA"), ("N", 0, "appendage.N_modes"), ("N", 1.5, "appendage.N_modes"),
])
def test_core_appendage_rejects_bad_values(field, value, label):
    kw = dict(L=7.5, rhoA=0.087, EI=84.0, m_tip=1.5, zeta=0.001, N=5)
    kw[field] = value
    with pytest.raises(ValueError, match=rf"'{label}'"):
        Appendage(**kw)


@pytest.mark.parametrize("tau", [0.0, -22.0, math.nan, math.inf])
def test_core_model_rejects_bad_tau(tau):
    with pytest.raises(ValueError, match="'tau'"):
        CoupledModel.build(Hub(1250.0, 1.0), Appendage(7.5, 0.087, 84.0, 1.5, 0.001, 5), tau=tau, c_M=0.07)


def test_large_N_accepted_by_schema_and_model():
    p = P.validate({"appendage.N_modes": 20}, base=P.validate(PRESETS["boom"]))
    assert coupled_model(p).n_dof == 21


def test_yaml_errors_are_one_line(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("plant:\n  ros__parameters:\n    appendage: {EI: [1,\n")
    with pytest.raises(ValueError, match="invalid YAML") as info:
        P.load_yaml(broken)
    assert "\n" not in str(info.value)
    bad_value = tmp_path / "bad.yaml"
    bad_value.write_text("plant:\n  ros__parameters:\n    appendage:\n      EI: -5.0\n")
    with pytest.raises(ValueError, match="appendage.EI"):
        P.load_yaml(bad_value)
    with pytest.raises(ValueError, match="cannot read"):
        P.load_yaml(tmp_path / "missing.yaml")


def test_override_parsing():
    assert P.parse_override("appendage.N_modes=12") == ("appendage.N_modes", 12)
    with pytest.raises(ValueError, match="key=value"):
        P.parse_override("appendage.N_modes")


def test_load_config_applies_overrides_in_the_schema_of_the_file():
    from thermal_attitude.model.spacecraft import config as SC

    planar = loader.load_config(CONFIG / "boom.yaml", ["hub.I_hub=500", "appendage.N_modes=3"])
    assert planar == {**P.load_yaml(CONFIG / "boom.yaml")[1], "hub.I_hub": 500.0, "appendage.N_modes": 3}
    three_axis = loader.load_config(CONFIG / "two_wing.yaml", ["sun.S0=1000"])  # an appendage list: the 3-axis schema
    assert three_axis == {**SC.load_yaml(CONFIG / "two_wing.yaml")[1], "sun.S0": 1000.0}
    with pytest.raises(ValueError, match=r"^unknown parameter\(s\): hub.I_hub$"):  # a planar name on a 3-axis file
        loader.load_config(CONFIG / "two_wing.yaml", ["hub.I_hub=500"])
    with pytest.raises(ValueError, match="two_wing.yaml.missing: cannot read parameter file"):
        loader.load_config(CONFIG / "two_wing.yaml.missing")


def test_numbers_with_an_exponent_are_floats_as_the_node_reads_them(tmp_path):
    # PyYAML alone reads 1e3 and 8.7E-2 as strings; rcl's parameter-file parser (the node) reads doubles
    from thermal_attitude.studies.sweep import parse_vary

    assert P.parse_override("appendage.EI=1e3") == ("appendage.EI", 1000.0)
    path = tmp_path / "exp.yaml"
    path.write_text("plant:\n  ros__parameters:\n    appendage: {EI: 1e3, rhoA: 8.7E-2, N_modes: 3}\n")
    p = loader.load_config(path)
    assert (p["appendage.EI"], p["appendage.rhoA"], p["appendage.N_modes"]) == (1000.0, 0.087, 3)
    assert parse_vary("appendage.EI=1e2,2.5e2") == ("appendage.EI", [100.0, 250.0])
    assert P.parse_value("node.frame_id_1e3x") == "node.frame_id_1e3x"
