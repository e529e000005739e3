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
from capeval import io
from capeval.server.models import (
    ReferenceSet,
    Score,
    Status,
    Submission,
    pack_json,
    unpack_json,
)
from capeval.server.services.isolation import LimitExceeded, run_limited

GiB = 2**30


@dataclass(frozen=True)
class ScoringLimits:
    """What one scoring job may use: the address space of its process (None: no limit),
    its time, and how many times a job whose worker died is started at all. Scoring the
    40,504 val2014 images against 5 references takes about 1.5 GB and a few seconds."""

    memory_bytes: int | None = 8 * GiB
    timeout_seconds: float | None = 3600.0
    max_attempts: int = 3

    @classmethod
    def from_settings(cls, settings) -> ScoringLimits:
        return cls(settings.scoring_memory_bytes, settings.scoring_timeout_seconds,
                   settings.scoring_max_attempts)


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
        computed, failure = run_limited(compute_scores, (results, references, public),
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


def compute_scores(results: list, references: list[tuple], public: bool
                   ) -> tuple[list[dict], str | None]:
    """The Score rows of `results` against each reference set, or the reason they cannot
    be computed (bad results, no reference set). Runs in the job's own process."""
    try:
        loaded = io.load_results(results)
        computed = [_score(loaded, *reference, public=public) for reference in references]
        if not computed:
            raise ValueError("the split has no reference set yet; the organisers must "
                             "load one (capeval admin) before submissions can be scored")
        return computed, None
    except (io.CaptionFileError, ValueError) as error:
        return [], str(error)


def _given_up(lost: int) -> str:
    return (f"scoring was started {lost} times and its worker died each time before it "
            f"finished (killed, or out of the machine's memory); it is not tried again. "
            f"Fix: organisers can rescore it (capeval admin rescore) once the workers have "
            f"more memory or a lower CAPEVAL_SCORING_MEMORY_BYTES")


def _score(loaded: dict[int, str], reference_set_id: int, name: str, checksum: str,
           captions: dict[str, list[str]], *, public: bool) -> dict:
    """The Score fields of the loaded results against one reference set."""
    return {"reference_set_id": reference_set_id,
            **score_results(loaded, name, checksum, captions, public=public)}


def score_results(loaded: dict[int, str], name: str, checksum: str,
                  captions: dict, *, public: bool) -> dict:
    """Corpus scores, per-image scores (packed; public splits only) and the signature of
    results (image id -> caption) against the reference set `name` (its images only)."""
    refs = {int(image_id): caps for image_id, caps in captions.items()}
    missing = sorted(set(refs) - set(loaded))
    if missing:
        shown = ", ".join(map(str, missing[:5])) + (" ..." if len(missing) > 5 else "")
        raise ValueError(f"reference set {name}: no caption for {len(missing)} of its "
                         f"{len(refs)} images ({shown}); submit one caption per image")
    report = capeval.evaluate(refs, {i: loaded[i] for i in refs})
    per_image = None
    if public:
        per_image = pack_json({str(i): v for i, v in report.per_image.items()})
    return {"corpus": dict(report.scores), "per_image": per_image,
            "signature": f"{report.signature}|refs:{name}:{checksum[:12]}"}
