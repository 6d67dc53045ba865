"""ModelConfig: paper defaults, validation, TOML, hashes."""

from __future__ import annotations

import pytest

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ChannelConfig, MatchParams, ModelConfig


def test_paper_defaults():
    c = ModelConfig()
    assert (c.motor.window.s, c.motor.window.g, c.motor.window.k) == (4.0, 5, 0)
    assert (c.motor.repertoire.s, c.motor.repertoire.g, c.motor.repertoire.k) == (1.5, 1, 10)
    assert (c.motor.k1, c.motor.k2, c.motor.k3) == (0.24, 0.3, 1.2)
    assert (c.sensor.window.s, c.sensor.window.g, c.sensor.window.k) == (5.0, 5, 0)
    assert (c.sensor.repertoire.s, c.sensor.repertoire.g, c.sensor.repertoire.k) == (3.3, 1, 10)
    assert (c.sensor.k1, c.sensor.k2, c.sensor.k3) == (0.18, 0.3, 1.2)
    assert (c.similarity.s, c.similarity.g, c.similarity.k) == (1.5, 1, 10)
    assert (c.u, c.F, c.l, c.window_len, c.sample_rate_hz) == (1.2, 1.0, 30, 300, 6)
    assert c.matching == "joint" and c.similarity_reduce == "mean"
    assert c.omega_max == pytest.approx(2 * 0.22 / 0.16)
    assert c.dp_max == pytest.approx(1 / 300) and c.r_max == 4.0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"u": 0},
        {"u": float("nan")},
        {"l": 0},
        {"window_len": 301},
        {"matching": "sum"},
        {"similarity_reduce": "median"},
        {"lpf": "yes"},
        {"v_max": -1.0},
    ],
)
def test_bad_values_refused(kwargs):
    with pytest.raises(ConfigError):
        ModelConfig(**kwargs)


def test_bad_match_params_refused():
    with pytest.raises(ConfigError):
        MatchParams(s=0.0)
    with pytest.raises(ConfigError):
        MatchParams(g=0)
    with pytest.raises(ConfigError):
        ChannelConfig(k1=-0.1)


def test_toml_round_trip_and_errors(tmp_path):
    path = tmp_path / "aapd.toml"
    path.write_text(
        'matching = "per-dimension"\nu = 1.1\n[motor]\nk1 = 0.5\nwindow = { s = 3.0 }\n'
        "[similarity]\nk = 5\n"
    )
    c = ModelConfig.from_toml(path)
    assert c.matching == "per-dimension" and c.u == 1.1 and not c.joint
    assert c.motor.k1 == 0.5 and c.motor.window.s == 3.0 and c.motor.window.g == 5
    assert c.similarity.k == 5 and c.sensor == ModelConfig().sensor
    assert ModelConfig.from_dict(c.to_dict()) == c
    assert c.config_hash() != ModelConfig().config_hash()
    assert c.encoding_hash() == ModelConfig().encoding_hash()
    assert ModelConfig(l=15, window_len=300).encoding_hash() != ModelConfig().encoding_hash()
    for text, word in [
        ("nonsense = 1\n", "nonsense"),
        ("[motor]\nk9 = 1\n", "k9"),
        ("[motor]\nwindow = { q = 1 }\n", "q"),
        ("u = -1\n", "u"),
        ("u = [\n", "TOML"),
    ]:
        path.write_text(text)
        with pytest.raises(ConfigError, match=word):
            ModelConfig.from_toml(path)
    with pytest.raises(ConfigError, match="cannot read"):
        ModelConfig.from_toml(tmp_path / "missing.toml")
