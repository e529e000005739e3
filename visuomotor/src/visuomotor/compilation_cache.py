"""JAX's persistent compilation cache, for the command line and the tests.

Much of a short run's time is XLA compiling the same functions again: every `visuomotor`
command, every Ray worker of a comparison grid and every test process compiled them
from scratch. With the cache on, each compiled function is written to disk once and
loaded by every later process (2D insertion's trajectory-only test: 27 s with a cold
cache, 17 s warm; the cube pipeline test 101 s and 44 s). Within one process JAX
already keeps what it compiled, so a single cold run gains little.

`enable()` turns it on for this process and, through the environment, for the
processes it starts (Ray workers, subprocesses). Where: `$VISUOMOTOR_JAX_CACHE`, else
JAX's own `$JAX_COMPILATION_CACHE_DIR` if set, else the user cache directory
(`~/.cache/visuomotor/jax`); `VISUOMOTOR_JAX_CACHE=off` leaves the cache off. JAX keys
entries by the computation, the JAX and XLA versions, the flags and the machine, so a
stale entry is never loaded for a different program.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

#: The environment variable that chooses the cache directory ("off": no cache).
ENV = "VISUOMOTOR_JAX_CACHE"

#: JAX's own settings, passed on to child processes. Every compiled function is kept:
#: JAX's default keeps only those that took over a second to compile, but the many
#: small ones are what a short run spends its compile time on.
_JAX_SETTINGS = {
    "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
    "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0",
}


def default_dir() -> Path:
    """`$XDG_CACHE_HOME/visuomotor/jax`, or `~/.cache/visuomotor/jax`."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "visuomotor" / "jax"


def chosen_dir() -> Path | None:
    """The directory `enable()` would use, or None when the cache is turned off."""
    setting = os.environ.get(ENV, "").strip()
    if setting.lower() == "off":
        return None
    if setting:
        return Path(setting).expanduser()
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return Path(os.environ["JAX_COMPILATION_CACHE_DIR"]).expanduser()
    return default_dir()


def enable() -> Path | None:
    """Turn the cache on (see the module docstring); returns its directory, or None when
    `VISUOMOTOR_JAX_CACHE=off`. Call before the first compilation: JAX reads the
    setting when it first compiles."""
    path = chosen_dir()
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:  # a read-only home: run without the cache, say why
        warnings.warn(f"JAX compilation cache off: cannot create {path} ({error}); set "
                      f"{ENV}=DIR to a writable folder or {ENV}=off", stacklevel=2)
        return None
    os.environ["JAX_COMPILATION_CACHE_DIR"] = str(path)
    for name, value in _JAX_SETTINGS.items():
        os.environ.setdefault(name, value)

    import jax

    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs",
                      float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))
    jax.config.update("jax_persistent_cache_min_entry_size_bytes",
                      int(os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"]))
    return path


def child_environment() -> dict[str, str]:
    """The cache's environment variables as set now, for a Ray `runtime_env`."""
    names = ("JAX_COMPILATION_CACHE_DIR", *_JAX_SETTINGS)
    return {name: os.environ[name] for name in names if name in os.environ}
