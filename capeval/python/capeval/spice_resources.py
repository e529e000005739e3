"""What the official SPICE needs to run: its jar, Stanford CoreNLP 3.6.0, and a Java.

SPICE 1.0 (Anderson et al. 2016) is a Java program; capeval runs the official jar, as
pycocoevalcap does, rather than reimplement a dependency parser. It needs

1. `spice-1.0.jar` and its `lib/` folder: from the directory given as `data=` (or
   `--spice-data`), else `$CAPEVAL_SPICE_DATA`, else an installed pycocoevalcap 1.2
   (`pip install 'capeval[spice]'`);
2. Stanford CoreNLP 3.6.0 and its models (378 MB), which pycocoevalcap downloads from a
   web site on first use: here, `capeval fetch spice` downloads them from Maven Central
   into the user cache directory, checking each file's SHA-256 (they are also used where
   they already are: in the SPICE `lib/` folder or `$CAPEVAL_SPICE_JARS`);
3. Java 8 or newer on PATH (or `$JAVA_HOME`). From Java 9 the jar's serialisation
   library needs `--add-opens` flags, and from Java 15 the JDK has no JavaScript engine,
   which CoreNLP asks for: the standalone Nashorn (with its asm jars, also fetched) goes
   on the class path.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from capeval.meteor_resources import cache_directory

ENV_DATA = "CAPEVAL_SPICE_DATA"
ENV_JARS = "CAPEVAL_SPICE_JARS"
ENV_MAVEN = "CAPEVAL_MAVEN_URL"
MAVEN_CENTRAL = "https://repo1.maven.org/maven2"
SPICE_JAR = "spice-1.0.jar"
MAIN_CLASS = "edu.anu.spice.SpiceScorer"
#: The packages the jar's serialisation library reaches into (Java 9+ closes them).
OPENED_PACKAGES = ("java.lang", "java.util", "java.math", "java.util.concurrent",
                   "java.net", "java.text")


@dataclass(frozen=True)
class Jar:
    """A jar on Maven Central, pinned by its SHA-256 (measured on the download)."""

    group: str
    artifact: str
    version: str
    sha256: str
    classifier: str = ""
    #: Needed only on Java 15 and later (the JavaScript engine and what it uses).
    javascript: bool = False

    @property
    def name(self) -> str:
        suffix = f"-{self.classifier}" if self.classifier else ""
        return f"{self.artifact}-{self.version}{suffix}.jar"

    def url(self, base: str) -> str:
        return f"{base}/{self.group.replace('.', '/')}/{self.artifact}/{self.version}/{self.name}"


JARS: tuple[Jar, ...] = (
    Jar("edu.stanford.nlp", "stanford-corenlp", "3.6.0",
        "d341d5863276f55782c5ef73212222d6b3b48e02ae1951ab6de7618d28b12742"),
    Jar("edu.stanford.nlp", "stanford-corenlp", "3.6.0",
        "d285157bd7887ee3018094b5dbae092e49088b023361ccdb550ee1daf9b2c9bd", "models"),
    Jar("org.openjdk.nashorn", "nashorn-core", "15.4",
        "6f816e84dfd63a81d4eaa7829c08337bbaff3ec683ff3bf6bbd90d017a00dc6f", javascript=True),
    Jar("org.ow2.asm", "asm", "7.3.1",
        "2f67e11ceec819ebd88ddee5300aba699b1cbab2e20c22e97cf027d3be93959b", javascript=True),
    Jar("org.ow2.asm", "asm-commons", "7.3.1",
        "87cd8bb3c6bf6bcbb33fca48060c5065f66ebf6a3d7de9bf18bff51bcf156ebc", javascript=True),
    Jar("org.ow2.asm", "asm-tree", "7.3.1",
        "f91a4a8aa868c5c4665bb4fd134019a91f9f8b9216527fba295e3c8b5422b78b", javascript=True),
    Jar("org.ow2.asm", "asm-util", "7.3.1",
        "182128592742ed4883ac82bf205f137b6bfbe1234c68e6feb13759e75a85b729", javascript=True),
    Jar("org.ow2.asm", "asm-analysis", "7.3.1",
        "46b8a8efd4b94facb5ab4b35afe30ee0546ae7a43d2c64e6def56c2f168fefa5", javascript=True),
)

HOW_TO_GET = (
    "Fix: pip install 'capeval[spice]' (pycocoevalcap 1.2 ships spice-1.0.jar), then "
    "`capeval fetch spice` (CoreNLP 3.6.0 from Maven Central, 390 MB, once); or set "
    f"{ENV_DATA} to a directory holding {SPICE_JAR} and lib/; or leave SPICE out."
)


class SpiceUnavailableError(RuntimeError):
    """SPICE cannot run here (no jar, no CoreNLP, no or too old Java, too little memory);
    the message says what is missing and how to fix it, in one line."""


def jars_directory() -> Path:
    """Where `capeval fetch spice` puts the jars: `$CAPEVAL_SPICE_JARS`, else
    `spice-jars/` in the user cache directory."""
    if os.environ.get(ENV_JARS):
        return Path(os.environ[ENV_JARS])
    return cache_directory() / "spice-jars"


def parse_cache_directory() -> Path:
    """SPICE's cache of parsed captions (an LMDB database): in the user cache directory,
    never in the installed package."""
    return cache_directory() / "spice-parse-cache"


@dataclass(frozen=True)
class Java:
    """A Java runtime and its major version."""

    executable: Path
    major: int

    @classmethod
    def find(cls) -> Java:
        """`$JAVA_HOME/bin/java`, else `java` on PATH; Java 8 or newer."""
        home = os.environ.get("JAVA_HOME")
        candidate = Path(home) / "bin" / "java" if home else None
        if candidate is None or not candidate.is_file():
            found = shutil.which("java")
            if found is None:
                raise SpiceUnavailableError(
                    "SPICE runs the official Java jar and found no java (not on PATH, "
                    "JAVA_HOME unset). Fix: install Java 8 or newer (e.g. apt-get install "
                    "openjdk-17-jre-headless) or set JAVA_HOME.")
            candidate = Path(found)
        try:
            out = subprocess.run([str(candidate), "-version"], capture_output=True, text=True,
                                 timeout=60)
        except (OSError, subprocess.TimeoutExpired) as error:
            raise SpiceUnavailableError(
                f"{candidate} -version failed ({error}). Fix: repair the Java install or "
                "point JAVA_HOME at a working one.") from error
        major = java_major(out.stderr + out.stdout)
        if major is None:
            raise SpiceUnavailableError(
                f"{candidate} -version printed no version SPICE can read: "
                f"{(out.stderr or out.stdout).strip()[:120]!r}. Fix: point JAVA_HOME at a "
                "JDK or JRE 8 or newer.")
        if major < 8:
            raise SpiceUnavailableError(
                f"{candidate} is Java {major}; SPICE 1.0 needs Java 8 or newer. Fix: "
                "install a newer Java or point JAVA_HOME at one.")
        return cls(candidate, major)

    def flags(self) -> list[str]:
        """What the jar needs on this Java: the packages its serialiser opens (9+)."""
        if self.major < 9:
            return []
        return [f"--add-opens=java.base/{p}=ALL-UNNAMED" for p in OPENED_PACKAGES]


def java_major(version_text: str) -> int | None:
    """The major version in `java -version`'s output: `1.8.0_292` -> 8, `17.0.15` -> 17."""
    match = re.search(r'version "(\d+)(?:\.(\d+))?', version_text)
    if match is None:
        return None
    first = int(match.group(1))
    return int(match.group(2) or 0) if first == 1 else first


@dataclass(frozen=True)
class SpiceResources:
    """The SPICE jar, its lib/ folder and the CoreNLP / Nashorn jars."""

    spice_jar: Path
    jars: dict[str, Path]
    found_by: str

    @classmethod
    def find(cls, data: str | os.PathLike[str] | None = None) -> SpiceResources:
        """Locate everything (see the module's docstring for the order)."""
        if data is not None:
            directory, found_by = Path(data), "the spice data argument"
        elif os.environ.get(ENV_DATA):
            directory, found_by = Path(os.environ[ENV_DATA]), f"${ENV_DATA}"
        else:
            installed = _pycocoevalcap_spice_dir()
            if installed is None:
                raise SpiceUnavailableError(
                    f"SPICE needs the official {SPICE_JAR} and found none: no data "
                    f"directory given, {ENV_DATA} unset, pycocoevalcap not installed. "
                    + HOW_TO_GET)
            directory, found_by = installed, "the installed pycocoevalcap"
        jar = directory / SPICE_JAR
        if not jar.is_file() or not (directory / "lib").is_dir():
            raise SpiceUnavailableError(
                f"{directory} (from {found_by}) holds no {SPICE_JAR} with its lib/ folder. "
                + HOW_TO_GET)
        jars = {}
        for spec in JARS:
            for folder in (directory / "lib", jars_directory()):
                if (folder / spec.name).is_file():
                    jars[spec.name] = folder / spec.name
                    break
        return cls(jar, jars, found_by)

    def missing(self, java: Java) -> list[Jar]:
        """The jars this Java needs that are not here."""
        return [j for j in JARS if j.name not in self.jars and (not j.javascript
                                                                or java.major >= 15)]

    def classpath(self, java: Java) -> str:
        """The jar's class path: its lib/ folder (its manifest names the jars there; the
        ones that are missing there are added), CoreNLP, and Nashorn on Java 15+."""
        lost = self.missing(java)
        if lost:
            raise SpiceUnavailableError(
                f"SPICE needs {', '.join(j.name for j in lost)} and found "
                f"{'it' if len(lost) == 1 else 'them'} neither in {self.spice_jar.parent / 'lib'} "
                f"nor in {jars_directory()}. Fix: run `capeval fetch spice` (downloads "
                "them from Maven Central, checked by SHA-256).")
        extra = [str(p) for name, p in self.jars.items()
                 if java.major >= 15 or not _spec(name).javascript]
        return os.pathsep.join([str(self.spice_jar), *extra])


def _spec(name: str) -> Jar:
    return next(j for j in JARS if j.name == name)


def _pycocoevalcap_spice_dir() -> Path | None:
    import importlib.util

    spec = importlib.util.find_spec("pycocoevalcap")
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations))) / "spice"


def fetch(directory: Path | None = None, *, javascript: bool = True,
          progress: Callable[[str], None] | None = None) -> Path:
    """Download the jars SPICE needs (CoreNLP 3.6.0 and its models; with `javascript`
    Nashorn and asm too) from Maven Central (`$CAPEVAL_MAVEN_URL` for a mirror) into
    `directory` (default `jars_directory()`), each checked against its pinned SHA-256;
    files already there and intact are kept. Returns the directory."""
    directory = directory or jars_directory()
    say = progress or (lambda line: print(line, file=sys.stderr))
    base = os.environ.get(ENV_MAVEN, MAVEN_CENTRAL).rstrip("/")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SpiceUnavailableError(
            f"cannot create {directory}: {error.strerror}. Fix: set {ENV_JARS} to a "
            "writable directory.") from error
    for spec in JARS:
        if spec.javascript and not javascript:
            continue
        target = directory / spec.name
        if target.is_file() and _sha256(target) == spec.sha256:
            say(f"{spec.name}: already there")
            continue
        _download(spec, spec.url(base), target, say)
    return directory


def _download(spec: Jar, url: str, target: Path, say: Callable[[str], None]) -> None:
    partial = target.with_name(f"{target.name}.{os.getpid()}.partial")
    digest = hashlib.sha256()
    try:
        with urllib.request.urlopen(url, timeout=60) as response, partial.open("wb") as out:
            total = int(response.headers.get("Content-Length") or 0)
            done, shown = 0, -1
            while chunk := response.read(1 << 20):
                out.write(chunk)
                digest.update(chunk)
                done += len(chunk)
                tenth = done * 10 // total if total else 0
                if tenth != shown:
                    shown = tenth
                    say(f"{spec.name}: {done / 1e6:.1f} of {total / 1e6:.1f} MB")
    except OSError as error:
        partial.unlink(missing_ok=True)
        raise SpiceUnavailableError(
            f"cannot download {url}: {error}. Fix: check the network, or set "
            f"{ENV_MAVEN} to a Maven mirror, or put {spec.name} in {target.parent} by "
            "hand.") from error
    if digest.hexdigest() != spec.sha256:
        partial.unlink(missing_ok=True)
        raise SpiceUnavailableError(
            f"{url}: the download's SHA-256 is {digest.hexdigest()}, not the pinned "
            f"{spec.sha256}: not the file SPICE was measured with. Fix: retry, or check "
            f"what {ENV_MAVEN} points at.")
    os.replace(partial, target)
    say(f"{spec.name}: done")


def _sha256(path: Path) -> str:
    with path.open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()
