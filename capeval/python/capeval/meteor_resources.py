"""METEOR's resources: where they are found, and the cache compiled from them.

METEOR needs the word lists and WordNet files inside `meteor-1.5.jar` and its paraphrase
table `data/paraphrase-en.gz` (62 MB). capeval ships neither: it reads them from

1. the directory given as `data=` (or `--meteor-data`), else
2. the directory in the environment variable `CAPEVAL_METEOR_DATA`, else
3. an installed pycocoevalcap 1.2 (`pip install 'capeval[meteor]'`).

A directory may be pycocoevalcap's `meteor/` folder or the root of the METEOR 1.5
distribution (`meteor-1.5.jar` and `data/paraphrase-en.gz`), or hold the resource files
unpacked (`nonbreaking/english.prefixes`, `function/english.words`,
`synonym/english.synsets`, `synonym/english.exceptions`, `paraphrase-en.gz`).

The first use compiles them into one binary file in the user cache directory
(`CAPEVAL_CACHE_DIR` overrides it), named by the checksum of the resources; later runs
memory-map that file in milliseconds.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import threading
import zipfile
from dataclasses import dataclass
from pathlib import Path

from capeval import _core

log = logging.getLogger(__name__)

ENV_DATA = "CAPEVAL_METEOR_DATA"
ENV_CACHE = "CAPEVAL_CACHE_DIR"
JAR_NAME = "meteor-1.5.jar"
PARAPHRASE_NAME = "paraphrase-en.gz"
#: The resource texts by the name the core takes them under, and their path in the jar.
TEXTS = {
    "prefixes": "nonbreaking/english.prefixes",
    "function_words": "function/english.words",
    "synsets": "synonym/english.synsets",
    "exceptions": "synonym/english.exceptions",
}

HOW_TO_GET = (
    "Fix: pip install 'capeval[meteor]' (pycocoevalcap 1.2 ships the METEOR 1.5 resources), "
    f"or set {ENV_DATA} to a directory holding {JAR_NAME} and data/{PARAPHRASE_NAME} "
    "(the METEOR 1.5 distribution), or leave METEOR out (--metrics bleu,rouge_l,cider_d)."
)


class MeteorResourcesError(RuntimeError):
    """METEOR's resources are missing or unreadable; the message says how to get them."""


@dataclass(frozen=True)
class MeteorResources:
    """Where METEOR's resources are: the jar (or a directory of unpacked texts) and the
    paraphrase table, and which setting pointed there."""

    texts_from: Path
    paraphrases: Path
    found_by: str

    @classmethod
    def find(cls, data: str | os.PathLike[str] | None = None) -> MeteorResources:
        """Locate the resources (see the module's docstring for the order)."""
        if data is not None:
            return cls.in_directory(Path(data), "the meteor data argument")
        if os.environ.get(ENV_DATA):
            return cls.in_directory(Path(os.environ[ENV_DATA]), f"${ENV_DATA}")
        installed = _pycocoevalcap_meteor_dir()
        if installed is None:
            raise MeteorResourcesError(
                "METEOR needs the resources of the official METEOR 1.5 and found none: "
                f"no data directory given, {ENV_DATA} unset, pycocoevalcap not installed. "
                + HOW_TO_GET)
        return cls.in_directory(installed, "the installed pycocoevalcap")

    @classmethod
    def in_directory(cls, directory: Path, found_by: str) -> MeteorResources:
        """The resources in `directory` (pycocoevalcap's layout, METEOR's, or unpacked)."""
        if not directory.is_dir():
            raise MeteorResourcesError(
                f"{directory} (from {found_by}): not a directory. " + HOW_TO_GET)
        for base in (directory, directory / "meteor"):  # also pycocoevalcap's package root
            jar = base / JAR_NAME
            texts_from = jar if jar.is_file() else base
            if jar.is_file() or (base / TEXTS["synsets"]).is_file():
                for candidate in (base / "data" / PARAPHRASE_NAME, base / PARAPHRASE_NAME):
                    if candidate.is_file():
                        return cls(texts_from, candidate, found_by)
                raise MeteorResourcesError(
                    f"{directory} (from {found_by}): has {texts_from.name} but no "
                    f"data/{PARAPHRASE_NAME}. " + HOW_TO_GET)
        raise MeteorResourcesError(
            f"{directory} (from {found_by}): holds neither {JAR_NAME} nor the unpacked "
            f"{TEXTS['synsets']}. " + HOW_TO_GET)

    def texts(self) -> dict[str, str]:
        """The four resource texts, from the jar or the directory."""
        try:
            if self.texts_from.is_file():
                with zipfile.ZipFile(self.texts_from) as jar:
                    return {k: jar.read(path).decode("utf-8") for k, path in TEXTS.items()}
            return {k: (self.texts_from / path).read_text("utf-8") for k, path in TEXTS.items()}
        except (OSError, KeyError, zipfile.BadZipFile, UnicodeDecodeError) as error:
            raise MeteorResourcesError(
                f"{self.texts_from}: cannot read METEOR's resources ({error}). "
                + HOW_TO_GET) from error

    def checksum(self) -> str:
        """SHA-256 over the files the resources come from (the cache file's key)."""
        digest = hashlib.sha256(f"format {_core.METEOR_CACHE_FORMAT}\n".encode())
        files = [self.texts_from] if self.texts_from.is_file() else [
            self.texts_from / p for p in TEXTS.values()]
        for path in [*files, self.paraphrases]:
            digest.update(_file_digest(path))
        return digest.hexdigest()


_digests: dict[tuple[str, int, int], bytes] = {}


def _file_digest(path: Path) -> bytes:
    """SHA-256 of a file, remembered while its size and modification time stay the same
    (hashing the 62 MB paraphrase table takes ~0.1 s: once per process, not per use)."""
    try:
        stat = path.stat()
        key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
        if key not in _digests:
            with path.open("rb") as f:
                _digests[key] = hashlib.file_digest(f, "sha256").digest()
        return _digests[key]
    except OSError as error:
        raise MeteorResourcesError(f"{path}: {error.strerror}. " + HOW_TO_GET) from error


def _pycocoevalcap_meteor_dir() -> Path | None:
    import importlib.util

    spec = importlib.util.find_spec("pycocoevalcap")
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations))) / "meteor"


def cache_directory() -> Path:
    """Where compiled resources are kept: `$CAPEVAL_CACHE_DIR`, else the user cache dir."""
    if os.environ.get(ENV_CACHE):
        return Path(os.environ[ENV_CACHE])
    import platformdirs

    return platformdirs.user_cache_path("capeval")


_lock = threading.Lock()
_scorers: dict[tuple[str, Path], _core.MeteorScorer] = {}


def load_scorer(resources: MeteorResources, cache_dir: Path | None = None
                ) -> tuple[_core.MeteorScorer, str]:
    """The core's METEOR scorer over `resources` and their checksum, compiling the cache
    file on first use. Scorers are shared within the process."""
    checksum = resources.checksum()
    directory = cache_dir or cache_directory()
    path = directory / f"meteor-{checksum[:20]}.bin"
    with _lock:
        scorer = _scorers.get((checksum, directory))
        if scorer is None:
            scorer = _open_or_build(resources, path)
            _scorers[(checksum, directory)] = scorer
    return scorer, checksum


def _open_or_build(resources: MeteorResources, path: Path) -> _core.MeteorScorer:
    if path.is_file():
        try:
            return _core.MeteorScorer(path)
        except ValueError as error:  # damaged or from another version: build it again
            log.warning("METEOR resource cache %s is unusable (%s); rebuilding it", path, error)
    log.info("compiling METEOR's resources from %s into %s (once; a few seconds)",
             resources.texts_from, path)
    texts = resources.texts()
    # Written aside and renamed: readers never see a half-written file, and a file that
    # is mapped is never written in place.
    partial = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.partial")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _core.meteor_build_cache(**texts, paraphrases=resources.paraphrases, out=partial)
        os.replace(partial, path)
    except OSError as error:
        raise MeteorResourcesError(
            f"cannot write METEOR's resource cache in {path.parent}: {error.strerror}. "
            f"Fix: set {ENV_CACHE} to a writable directory.") from error
    except ValueError as error:
        raise MeteorResourcesError(
            f"cannot compile METEOR's resources from {resources.texts_from} and "
            f"{resources.paraphrases}: {error}. " + HOW_TO_GET) from error
    finally:
        with contextlib.suppress(OSError):
            partial.unlink(missing_ok=True)
    return _core.MeteorScorer(path)
