"""The 3-axis parameter schema and the `simulate` CLI on 3-axis configs: presets load, bad input is one line."""

import math

import numpy as np
import pytest

from thermal_attitude.cli import main
from thermal_attitude.model import spacecraft
from thermal_attitude.model.spacecraft import config

PRESETS = ["config/boom_3axis.yaml", "config/two_wing.yaml", "config/wings_and_boom.yaml"]


@pytest.mark.parametrize("path", PRESETS)
def test_presets_load_and_describe_a_spacecraft(path):
    _, p = config.load_yaml(path)
    assert config.is_spacecraft(p)
    names = p["appendages.names"]
    assert names and all(p[f"appendages.{n}.kind"] in ("panel", "boom") for n in names)


def test_planar_configs_are_not_spacecraft():
    from thermal_attitude.model import params as P

    for path in ("config/boom.yaml", "config/solar_panel.yaml"):
        assert not config.is_spacecraft(P.read_yaml(path)[1])


def _base():
    return config.load_yaml("config/two_wing.yaml")[1]


BAD = [
    ({"appendages.wing_pos.colour": "blue"}, "unknown parameter(s): appendages.wing_pos.colour"),
    ({"hub.spin": 1.0}, "unknown parameter(s): hub.spin"),
    ({"appendages.wing_pos.axis": [0.0, 1.1, 0.0]}, "'appendages.wing_pos.axis'"),
    ({"appendages.wing_pos.normal": [0.0, 0.6, 0.8]}, "must be perpendicular to appendages.wing_pos.axis"),
    ({"hub.J_hub": [-900.0, 0.0, 0.0, 0.0, 700.0, 0.0, 0.0, 0.0, 1100.0]}, "must all be > 0"),
    ({"hub.J_hub": [100.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 1100.0]}, "triangle inequality"),
    ({"hub.J_hub": [900.0, 5.0, 0.0, 0.0, 700.0, 0.0, 0.0, 0.0, 1100.0]}, "must be symmetric"),
    ({"hub.J_hub": [900.0, 700.0, 1100.0]}, "expected 9 numbers"),
    ({"appendages.wing_pos.L": math.nan}, "'appendages.wing_pos.L'"),
    ({"appendages.wing_pos.root": [0.0, math.nan, 0.0]}, "'appendages.wing_pos.root'"),
    ({"initial.omega": [0.0, math.inf, 0.0]}, "'initial.omega'"),
    ({"appendages.wing_pos.rhoA": -1.77}, "'appendages.wing_pos.rhoA'"),
    ({"appendages.wing_pos.kind": "wing"}, "'appendages.wing_pos.kind'"),
    ({"sun.direction": [0.0, 0.0, 2.0]}, "'sun.direction'"),
    ({"initial.quaternion": [1.0, 0.1, 0.0, 0.0]}, "'initial.quaternion'"),
    ({"appendages.names": []}, "give at least one appendage"),
    ({"appendages.names": ["wing_pos", "wing_pos"]}, "duplicate names"),
    ({"appendages.names": ["names"]}, "not a valid name"),
]


@pytest.mark.parametrize(("override", "message"), BAD)
def test_bad_values_give_one_clear_line(override, message):
    with pytest.raises(ValueError) as exc:
        config.validate(override, base=_base())
    text = str(exc.value)
    assert message in text and "\n" not in text


def test_new_appendage_in_the_list_takes_the_defaults():
    p = config.validate({"appendages.names": ["wing_pos", "wing_neg", "extra"],
                         "appendages.extra.root": [0.0, 0.0, 1.0], "appendages.extra.axis": [0.0, 0.0, 1.0],
                         "appendages.extra.normal": [1.0, 0.0, 0.0]}, base=_base())
    assert p["appendages.extra.kind"] == "boom" and p["appendages.extra.L"] == 7.5


@pytest.mark.parametrize(("text", "message"), [
    ("plant:\n  ros__parameters:\n    appendages:\n      names: [a]\n      a: {axis: [1.0, 1.0, 0.0]}\n",
     "'appendages.a.axis'"),
    ("plant:\n  ros__parameters:\n    appendages: {names: [a\n", "invalid YAML"),
    ("plant:\n  ros__parameters:\n    appendages:\n      names: [a]\n      b: {L: 3.0}\n",
     "unknown parameter(s): appendages.b.L"),
])
def test_bad_files_give_one_line_and_exit_2(tmp_path, capsys, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError) as exc:
        config.load_yaml(path)
    assert message in str(exc.value) and str(path) in str(exc.value) and "\n" not in str(exc.value)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


@pytest.mark.slow
def test_cli_writes_the_3axis_columns(tmp_path):
    out = tmp_path / "run.csv"
    assert main(["simulate", "config/wings_and_boom.yaml", "--duration", "2", "--set", "sim.dt=0.05",
                 "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:17] == ["t", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "Tx", "Ty", "Tz", "ux", "uy", "uz",
                           "Hx", "Hy", "Hz"]
    for name in ("wing_pos", "wing_neg"):
        assert {f"{name}.tip_x", f"{name}.tip_y", f"{name}.tip_z", f"{name}.dT", f"{name}.S"} <= set(header)
    assert {"mag_boom.dT_1", "mag_boom.dT_2", "mag_boom.S"} <= set(header)
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (41, len(header))
    ref = spacecraft.simulate(config.validate({"sim.dt": 0.05}, base=config.load_yaml(PRESETS[2])[1]),
                              duration=2.0)
    assert np.array_equal(data[:, header.index("Tz")], ref["Tz"])


def test_cli_refuses_what_the_3axis_engine_does_not_offer(tmp_path, capsys):
    assert main(["simulate", PRESETS[1], "--method", "central_difference", "--out", str(tmp_path / "a.csv")]) == 2
    assert "--method exact" in capsys.readouterr().err
