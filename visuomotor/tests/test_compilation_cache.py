"""The persistent compilation cache: where it goes, that it is written, and that it can
be turned off (each case in a fresh process: JAX reads the setting once per process)."""

import os
import subprocess
import sys

COMPILE = ("from visuomotor import compilation_cache; import jax; "
           "print(compilation_cache.enable()); jax.jit(lambda x: x * 2.0 + 1.0)(3.0)")


def _run(env_changes, tmp_path):
    env = {k: v for k, v in os.environ.items()
           if k not in ("VISUOMOTOR_JAX_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    env.update(env_changes, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    done = subprocess.run([sys.executable, "-c", COMPILE], env=env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip(), done.stderr


def test_a_compiled_function_is_written_to_the_chosen_directory(tmp_path):
    cache = tmp_path / "cache"
    assert _run({"VISUOMOTOR_JAX_CACHE": str(cache)}, tmp_path)[0] == str(cache)
    assert any(cache.iterdir())


def test_the_default_is_the_user_cache_directory(tmp_path):
    expected = tmp_path / "xdg" / "visuomotor" / "jax"
    assert _run({}, tmp_path)[0] == str(expected)
    assert any(expected.iterdir())


def test_jaxs_own_setting_is_kept(tmp_path):
    own = tmp_path / "own"
    assert _run({"JAX_COMPILATION_CACHE_DIR": str(own)}, tmp_path)[0] == str(own)
    assert any(own.iterdir())


def test_off_writes_nothing(tmp_path):
    assert _run({"VISUOMOTOR_JAX_CACHE": "off"}, tmp_path)[0] == "None"
    assert not (tmp_path / "xdg").exists()


def test_an_unwritable_directory_warns_and_runs_without(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out, err = _run({"VISUOMOTOR_JAX_CACHE": str(blocker / "cache")}, tmp_path)
    assert out == "None"
    assert "JAX compilation cache off: cannot create" in err and "VISUOMOTOR_JAX_CACHE" in err
