"""Scoring one submission: the job a worker runs, safe to run again.

A submission is scored against every reference set of its split (c5, c40, ...), each on
the images that set covers. The job is idempotent and retry-safe: it claims the
submission (queued -> scoring, counting the attempt) in one transaction, computes
without holding the database, and stores all scores and the final status in a second
transaction, so a worker that dies in between leaves the submission in `scoring`, and
the retried job (the queue re-delivers it) scores it again from the start; a submission
already scored is left alone, so it ends scored exactly once.

The computation runs in a child process under `ScoringLimits` (memory, time): a job that
cannot finish ends `failed` with the reason and the worker goes on. A job whose worker
died anyway (killed from outside while scoring) is tried at most `max_attempts` times.
"""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import delete, select
from sqlalchemy.orm import Session, sessionmaker

import capeval
from capeval import io, metric_registry
from capeval.server.models import (
    ReferenceSet,
    Score,
    Status,
    Submission,
    pack_json,
    unpack_json,
)
from capeval.server.services.isolation import LimitExceeded, run_limited
from capeval.significance import DEFAULT_RESAMPLES, DEFAULT_SEED, confidence_intervals

GiB = 2**30
#: The leaderboard's 95 % intervals: bootstrap resamples of the images, and their seed.
INTERVAL_RESAMPLES, INTERVAL_SEED = DEFAULT_RESAMPLES, DEFAULT_SEED
#: A private split's scores get intervals only over this many images: a bound is the
#: corpus score of one resample, and over a handful of images a resample that draws one
#: image every time is likely (n^(1-n)), which would show that image's own score.
MIN_PRIVATE_INTERVAL_IMAGES = 50


@dataclass(frozen=True)
class ScoringLimits:
    """What one scoring job may use: the address space of its process (None: no limit),
    its time, and how many times a job whose worker died is started at all. Scoring the
    40,504 val2014 images against 5 references takes about 1.5 GB and a few seconds.
    With `spice` the job also runs the official SPICE jar (its Java heap `spice_memory`
    counts against `memory_bytes`): minutes to hours, the parse cache aside."""

    memory_bytes: int | None = 8 * GiB
    timeout_seconds: float | None = 3600.0
    max_attempts: int = 3
    spice: bool = False
    spice_memory: str | None = None

    @classmethod
    def from_settings(cls, settings) -> ScoringLimits:
        return cls(settings.scoring_memory_bytes, settings.scoring_timeout_seconds,
                   settings.scoring_max_attempts, settings.spice == "on",
                   settings.spice_memory)


#: What the JVM of SPICE takes beyond its heap (metaspace, code, threads, CoreNLP's
#: native buffers), and what the scoring process itself needs beside it.
SPICE_OVERHEAD_BYTES = 4 * GiB


def check_spice(limits: ScoringLimits) -> None:
    """With SPICE on, fail at start-up rather than at the first submission when it
    cannot run (`SpiceUnavailableError` says why), or when the job's memory limit leaves
    its Java heap no room."""
    if not limits.spice:
        return
    from capeval.spice import Spice, memory_bytes
    from capeval.spice_resources import SpiceUnavailableError

    spice = Spice(memory=limits.spice_memory)
    need = memory_bytes(spice.memory) + SPICE_OVERHEAD_BYTES
    if limits.memory_bytes is not None and limits.memory_bytes < need:
        raise SpiceUnavailableError(
            f"SPICE's Java heap ({spice.memory}) and the scoring process need about "
            f"{need / GiB:.0f} GiB, and CAPEVAL_SCORING_MEMORY_BYTES allows "
            f"{limits.memory_bytes / GiB:.1f} GiB. Fix: raise CAPEVAL_SCORING_MEMORY_BYTES, "
            "lower CAPEVAL_SPICE_MEMORY (CoreNLP needs about 3G), or set CAPEVAL_SPICE=off.")


DEFAULT_LIMITS = ScoringLimits()


def check_meteor_resources() -> None:
    """Fail at start-up rather than at the first submission when METEOR's resources are
    missing (`capeval.MeteorResourcesError` says how to get them); on a first start this
    compiles their cache (a few seconds)."""
    capeval.Meteor()


def score_submission(sessions: sessionmaker[Session], submission_id: int,
                     limits: ScoringLimits = DEFAULT_LIMITS) -> Status:
    """Score the submission if it is queued (or was left scoring by a crashed job);
    returns its status afterwards."""
    with sessions.begin() as session:
        sub = session.get(Submission, submission_id, with_for_update=True)
        if sub is None:
            raise LookupError(f"no submission {submission_id}")
        if sub.status is Status.QUEUED:
            sub.advance(Status.SCORING)
            sub.lost_attempts = 0
        elif sub.status is Status.SCORING:  # the worker of the last attempt died
            sub.lost_attempts += 1
            if sub.lost_attempts >= limits.max_attempts:
                sub.advance(Status.FAILED, _given_up(sub.lost_attempts))
                return sub.status
        else:
            return sub.status  # scored already, or not yet validated: nothing to do
        sub.attempts += 1
        results = unpack_json(sub.results)
        public = sub.split.public
        reference_sets = session.scalars(
            select(ReferenceSet).where(ReferenceSet.split_id == sub.split_id)
            .order_by(ReferenceSet.id)).all()
        references = [(rs.id, rs.name, rs.checksum, unpack_json(rs.captions))
                      for rs in reference_sets]

    try:
        computed, failure = run_limited(compute_scores, (results, references, public,
                                                         limits.spice, limits.spice_memory),
                                        memory_bytes=limits.memory_bytes,
                                        timeout_seconds=limits.timeout_seconds)
    except LimitExceeded as exceeded:
        computed, failure = [], str(exceeded)

    with sessions.begin() as session:
        sub = session.get(Submission, submission_id, with_for_update=True)
        if sub.status is not Status.SCORING:  # another delivery of this job finished first
            return sub.status
        session.execute(delete(Score).where(Score.submission_id == submission_id))
        if failure is not None:
            sub.advance(Status.FAILED, failure)
        else:
            session.add_all(Score(submission_id=submission_id, **fields) for fields in computed)
            sub.advance(Status.SCORED)
        return sub.status


def compute_scores(results: list, references: list[tuple], public: bool,
                   spice: bool = False, spice_memory: str | None = None
                   ) -> tuple[list[dict], str | None]:
    """The Score rows of `results` against each reference set, or the reason they cannot
    be computed (bad results, no reference set, SPICE failing). Runs in the job's own
    process."""
    from capeval.spice import SpiceError
    from capeval.spice_resources import SpiceUnavailableError

    try:
        loaded = io.load_results(results)
        scorer = None
        if spice:
            from capeval.spice import Spice

            scorer = Spice(memory=spice_memory)
        computed = [_score(loaded, *reference, public=public, spice=scorer)
                    for reference in references]
        if not computed:
            raise ValueError("the split has no reference set yet; the organisers must "
                             "load one (capeval admin) before submissions can be scored")
        return computed, None
    except (io.CaptionFileError, ValueError) as error:
        return [], str(error)
    except (SpiceError, SpiceUnavailableError) as error:
        return [], (f"SPICE failed: {error}. Fix: organisers can rescore it once SPICE "
                    "runs (capeval admin rescore), or turn it off (CAPEVAL_SPICE=off)")


def _given_up(lost: int) -> str:
    return (f"scoring was started {lost} times and its worker died each time before it "
            f"finished (killed, or out of the machine's memory); it is not tried again. "
            f"Fix: organisers can rescore it (capeval admin rescore) once the workers have "
            f"more memory or a lower CAPEVAL_SCORING_MEMORY_BYTES")


def _score(loaded: dict[int, str], reference_set_id: int, name: str, checksum: str,
           captions: dict[str, list[str]], *, public: bool, spice=None) -> dict:
    """The Score fields of the loaded results against one reference set."""
    return {"reference_set_id": reference_set_id,
            **score_results(loaded, name, checksum, captions, public=public, spice=spice)}


def score_results(loaded: dict[int, str], name: str, checksum: str,
                  captions: dict, *, public: bool, spice=None) -> dict:
    """Corpus scores, per-image scores (packed; public splits only), their intervals and
    the signature of results (image id -> caption) against the reference set `name` (its
    images only); with `spice` (a `capeval.spice.Spice`) SPICE too."""
    refs = {int(image_id): caps for image_id, caps in captions.items()}
    missing = sorted(set(refs) - set(loaded))
    if missing:
        shown = ", ".join(map(str, missing[:5])) + (" ..." if len(missing) > 5 else "")
        raise ValueError(f"reference set {name}: no caption for {len(missing)} of its "
                         f"{len(refs)} images ({shown}); submit one caption per image")
    metrics = None if spice is None else [*metric_registry.CORE_NAMES, "spice"]
    report = capeval.evaluate(refs, {i: loaded[i] for i in refs}, metrics, spice=spice)
    per_image = None
    if public:
        per_image = pack_json({str(i): v for i, v in report.per_image.items()})
    intervals = None
    if public or len(refs) >= MIN_PRIVATE_INTERVAL_IMAGES:
        intervals = {key: [e.lower, e.upper] for key, e in confidence_intervals(
            report, resamples=INTERVAL_RESAMPLES, seed=INTERVAL_SEED).items()}
    return {"corpus": dict(report.scores), "per_image": per_image, "intervals": intervals,
            "signature": f"{report.signature}|refs:{name}:{checksum[:12]}"
                         f"|ci:{INTERVAL_RESAMPLES},seed{INTERVAL_SEED}"}
