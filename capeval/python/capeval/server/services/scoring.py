"""Scoring one submission: the job a worker runs, safe to run again.

A submission is scored against every reference set of its split (c5, c40, ...), each on
the images that set covers. The job is idempotent and retry-safe: it claims the
submission (queued -> scoring, counting the attempt) in one transaction, computes
without holding the database, and stores all scores and the final status in a second
transaction, so a worker that dies in between leaves the submission in `scoring`, and
the retried job (the queue re-delivers it) scores it again from the start; a submission
already scored is left alone, so it ends scored exactly once.
"""

from __future__ import annotations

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


def check_meteor_resources() -> None:
    """Fail at start-up rather than at the first submission when METEOR's resources are
    missing (`capeval.MeteorResourcesError` says how to get them); on a first start this
    compiles their cache (a few seconds)."""
    capeval.Meteor()


def score_submission(sessions: sessionmaker[Session], submission_id: int) -> Status:
    """Score the submission if it is queued (or was left scoring by a crashed job);
    returns its status afterwards."""
    with sessions.begin() as session:
        sub = session.get(Submission, submission_id, with_for_update=True)
        if sub is None:
            raise LookupError(f"no submission {submission_id}")
        if sub.status is Status.QUEUED:
            sub.advance(Status.SCORING)
        elif sub.status is not Status.SCORING:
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
        loaded = io.load_results(results)
        computed = [_score(loaded, *reference, public=public) for reference in references]
        if not computed:
            raise ValueError("the split has no reference set yet; the organisers must "
                             "load one (capeval admin) before submissions can be scored")
        failure = None
    except (io.CaptionFileError, ValueError) as error:
        computed, failure = [], str(error)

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
