"""Scenarios: the public keys, overrides, and every kind of bad input refused with a
one-line error naming the key (and the file)."""

from __future__ import annotations

import re

import pytest

from afe_lab import ConfigError, Simulation, load_scenario


def test_paper_sim1_values():
    s = load_scenario("paper-sim1")
    assert s.get("environment.stiffness") == 1500.0
    assert s.get("environment.position") == 0.8
    assert [s.get(f"gains.{k}") for k in ("Lambda", "K_V", "K_p", "Gamma_phi", "Gamma_F",
                                          "Gamma_Xi", "K_F")] == [2.5, 150, 150, 5, 5e4, 7e-6,
                                                                  4e-3]
    assert s.get("signals.force.x") == {"type": "sine", "offset": 10.0, "amplitude": 5.0,
                                        "omega": 3.0, "phase": 0.0}
    assert s.get("initial.phi_hat") == {"m2": 0.5}
    sim = Simulation(s)
    assert sim.nominal_model.tool_position(sim.q0) == pytest.approx([0.75, 0.28])
    assert sim.q0[1] > 0  # elbow q2 > 0
    assert sim.true_model.phi.tolist() == [0.8]


def test_overrides_and_round_trip(tmp_path):
    s = load_scenario("paper-sim1", ["gains.K_F=8e-3", "sim.duration=2",
                                     'signals.force.x={type = "step", amplitude = 5}'])
    assert s.get("gains.K_F") == 8e-3 and s.get("sim.duration") == 2.0
    assert s.get("signals.force.x")["type"] == "step"
    path = tmp_path / "copy.toml"
    path.write_text(s.to_toml())
    again = load_scenario(path)
    assert again.data == s.data


def test_extends_inherits_and_overrides():
    s2 = load_scenario("paper-sim2-friction")
    assert s2.get("environment.friction.enabled") is True
    assert s2.get("gains.K_F") == 4e-3
    s3 = load_scenario("paper-sim3-stiff")
    assert s3.get("environment.stiffness") == 1.5e4 and s3.get("gains.Gamma_Xi") == 7e-7


BAD_OVERRIDES = [
    ("gains.K_FF=1", "gains.K_FF", "unknown key"),
    ("sim.dt=0", "sim.dt", "> 0"),
    ("sim.dt=-1e-3", "sim.dt", "> 0"),
    ("sim.duration=0", "sim.duration", "> 0"),
    ("environment.stiffness=-5", "environment.stiffness", "> 0"),
    ("environment.stiffness=nan", "environment.stiffness", "finite"),
    ("environment.stiffness=inf", "environment.stiffness", "finite"),
    ('gains.K_p="big"', "gains.K_p", "number"),
    ("gains.Lambda=true", "gains.Lambda", "number"),
    ("sim.control=fast", "sim.control", "one of"),
    ("signals.force.x={type = \"saw\"}", "signals.force.x", "type"),
    ("signals.force.x={type = \"sine\", omega = -1}", "signals.force.x.omega", ">= 0"),
    ("nonsense", "nonsense", "KEY=VALUE"),
]


@pytest.mark.parametrize(("override", "key", "words"), BAD_OVERRIDES)
def test_bad_overrides_name_the_key(override, key, words):
    with pytest.raises(ConfigError) as info:
        load_scenario("paper-sim1", [override])
    message = str(info.value)
    assert key in message and words in message


def test_gain_list_of_the_wrong_length():
    with pytest.raises(ConfigError, match=r"gains\.K_V"):
        Simulation("paper-sim1", {"gains.K_V": [1.0, 2.0, 3.0]})


def test_unknown_scenario_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=re.escape("unknown scenario 'paper-sim9'")):
        load_scenario("paper-sim9")
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


def test_bad_files_name_the_file_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[gains\nK_F = 1")
    with pytest.raises(ConfigError, match=re.escape(str(bad)) + r".*malformed TOML"):
        load_scenario(bad)
    bad.write_text("[gains]\nK_F = 1\nK_G = 2\n")
    with pytest.raises(ConfigError, match=re.escape(str(bad) + ": gains.K_G: unknown key")):
        load_scenario(bad)
    bad.write_text('extends = "paper-sim1"\n[sim]\ndt = -1.0\n')
    with pytest.raises(ConfigError, match=re.escape(str(bad) + ": sim.dt")):
        load_scenario(bad)
    bad.write_text("robot = \"delta\"\n")
    with pytest.raises(ConfigError, match=re.escape("unknown robot 'delta'")):
        Simulation(load_scenario(bad))


def test_unreachable_initial_position():
    with pytest.raises(ConfigError, match=r"initial\.tool_position"):
        Simulation("paper-sim1", {"initial.tool_position": [3.0, 0.0]})
