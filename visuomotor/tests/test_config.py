"""Experiment configs: typed loading and errors that name the file, the key and the fix."""

from __future__ import annotations

import dataclasses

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
        load_config(_write(tmp_path, 'name = "t"\ntask = "peg2d"\n[algorithm]\niterations = "a"\n'))
    with pytest.raises(ConfigError, match=r"missing key.*task"):
        load_config(_write(tmp_path, 'name = "t"\n'))


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(_write(tmp_path, "name = \n"))
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "nope.toml")


def test_a_choice_outside_its_list_names_the_file_the_key_and_the_choices(tmp_path):
    with pytest.raises(ConfigError, match=r"exp\.toml: gps\.method = 'admm' is not a choice "
                                          r"here\. Fix: use one of 'none', 'badmm', 'mdgps', "
                                          r"'dgd'\."):
        load_config(_write(tmp_path, 'name = "t"\ntask = "peg2d"\n[gps]\nmethod = "admm"\n'))
    with pytest.raises(ConfigError, match=r"dynamics\.prior = True is not a choice"):
        load_config(_write(tmp_path, 'name = "t"\ntask = "peg2d"\n[dynamics]\nprior = true\n'))
    with pytest.raises(ConfigError, match=r"task = 'peg4d' is not a registered task\. Fix: "
                                          r"use one of 'peg2d', 'peg3d'"):
        load_config(_write(tmp_path, 'name = "t"\ntask = "peg4d"\n'))


def test_arrays_load_as_tuples_of_their_checked_items(tmp_path):
    cfg = load_config(_write(tmp_path, 'name = "t"\ntask = "peg2d"\n[gps]\nhidden = [16, 8]\n'))
    assert cfg.gps.hidden == (16, 8) and cfg.baseline.gp_exclude == ()
    with pytest.raises(ConfigError, match=r"gps\.hidden\[1\] = 1\.5 is a float, expected int"):
        load_config(_write(tmp_path, 'name = "t"\ntask = "peg2d"\n[gps]\nhidden = [16, 1.5]\n'))
    with pytest.raises(ConfigError, match=r"gps\.hidden = 16 is an int, expected a list"):
        load_config(_write(tmp_path, 'name = "t"\ntask = "peg2d"\n[gps]\nhidden = 16\n'))


def test_the_choices_are_the_registries_names():
    """Each Literal of the config lists what the code that acts on it knows, no more and
    no less: a name added to one and not the other fails here."""
    from typing import get_args

    from visuomotor import config
    from visuomotor.algorithms import GPS_LEARNERS
    from visuomotor.algorithms.controller_search import METHODS as CONTROLLER_METHODS
    from visuomotor.algorithms.network_search import METHODS as NETWORK_METHODS
    from visuomotor.gps.observations import NETWORKS
    from visuomotor.policy.networks import ACTIVATIONS
    from visuomotor.policy.vision import HEADS

    assert get_args(config.GPSMethod) == tuple(GPS_LEARNERS)
    assert get_args(config.BaselineMethod) == ("none", *CONTROLLER_METHODS, "pilco")
    assert set(NETWORK_METHODS) <= set(CONTROLLER_METHODS)
    assert get_args(config.Activation) == tuple(ACTIVATIONS)
    assert get_args(config.VisionHead) == HEADS
    assert get_args(config.NetworkKind) == tuple(NETWORKS)


def test_the_pose_section_is_typed_and_the_pipeline_follows_it(tmp_path):
    from visuomotor.reproduce.pipeline import Pipeline

    base = 'name = "e2e"\ntask = "arm7_cube"\n[gps]\nmethod = "badmm"\n'
    with pytest.raises(ConfigError, match=r"pose\.images = 'many'.*expected int"):
        load_config(_write(tmp_path, base + 'network = "visuomotor"\n[pose]\nimages = "many"\n'))
    end_to_end = load_config(_write(tmp_path, base + 'network = "visuomotor"\n'
                                    "[pose]\nimages = 40\nsteps = 7\n"))
    assert (end_to_end.pose.images, end_to_end.pose.steps, end_to_end.pose.scene_images) \
        == (40, 7, 100)
    full_state = load_config(_write(tmp_path, base.replace("e2e", "fs")
                                    + 'network = "full_state"\n'))
    pipeline = Pipeline((full_state, end_to_end), tmp_path / "out")
    assert pipeline.pose_settings == end_to_end.pose
    too_few = end_to_end.replace(pose=dataclasses.replace(end_to_end.pose, images=3))
    with pytest.raises(ValueError, match=r"pose\.images must be at least 10"):
        Pipeline((full_state, too_few), tmp_path / "out")


def test_a_comparison_file_is_typed_by_the_same_loader(tmp_path):
    from visuomotor.reproduce.comparison.spec import load_comparison

    text = ('name = "c"\nseeds = [0, 1]\n[base]\ntask = "peg2d"\n'
            '[[methods]]\nlabel = "GPS"\n[[methods]]\nlabel = "CEM"\n')
    comparison = load_comparison(_write(tmp_path, text))
    assert comparison.title == "c" and comparison.sweep_seeds == (0,)
    assert [m.label for m in comparison.methods] == ["GPS", "CEM"]
    with pytest.raises(ConfigError, match=r"unknown key\(s\) methods\[1\]\.lable"):
        load_comparison(_write(tmp_path, text.replace('label = "CEM"', 'lable = "CEM"')))
    with pytest.raises(ConfigError, match=r"seeds\[1\] = 'one' is a str, expected int"):
        load_comparison(_write(tmp_path, text.replace("[0, 1]", '[0, "one"]')))
