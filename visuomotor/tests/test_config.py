"""Experiment configs: typed loading and errors that name the file, the key and the fix."""

from __future__ import annotations

import pytest

from visuomotor.config import ConfigError, load_config


def _write(tmp_path, text):
    path = tmp_path / "exp.toml"
    path.write_text(text)
    return path


def test_values_are_typed_and_defaults_filled(tmp_path):
    cfg = load_config(_write(tmp_path, """
name = "t"
task = "peg2d"
[algorithm]
iterations = 3
kl_step = 2
[dynamics]
prior = "none"
"""))
    assert cfg.algorithm.iterations == 3 and cfg.algorithm.kl_step == 2.0
    assert isinstance(cfg.algorithm.kl_step, float)
    assert cfg.dynamics.prior == "none" and cfg.dynamics.max_clusters == 20


def test_unknown_key_is_named_with_the_valid_ones(tmp_path):
    path = _write(tmp_path, 'name = "t"\ntask = "peg2d"\n[algorithm]\niteratons = 3\n')
    with pytest.raises(ConfigError, match=r"exp\.toml: unknown key\(s\) algorithm\.iteratons"):
        load_config(path)


def test_wrong_type_and_missing_key(tmp_path):
    with pytest.raises(ConfigError, match=r"algorithm\.iterations = 'a'.*expected int"):
        load_config(_write(tmp_path, 'name = "t"\ntask = "x"\n[algorithm]\niterations = "a"\n'))
    with pytest.raises(ConfigError, match=r"missing key.*task"):
        load_config(_write(tmp_path, 'name = "t"\n'))


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(_write(tmp_path, "name = \n"))
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "nope.toml")
