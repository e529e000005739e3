"""Small server test data: references, results, a queued submission."""

from __future__ import annotations

from capeval.server.models import Challenge, Split, Status, Submission, Team, pack_json
from capeval.server.services.references import add_reference_set

REFS = {
    1: ["a dog runs on the grass", "a brown dog running", "dog in a park"],
    2: ["two people ride bikes", "cyclists on a road", "people riding bicycles"],
    3: ["a plate of food", "a meal on a table", "food served on a white plate"],
}
RESULTS = [{"image_id": 1, "caption": "a dog running on grass"},
           {"image_id": 2, "caption": "people riding bikes on a road"},
           {"image_id": 3, "caption": "a white plate with food"}]


def queued_submission(sessions, public=True, results=RESULTS, reference_sets=(("c5", REFS),)):
    """A queued submission in a challenge of its own."""
    with sessions.begin() as session:
        n = session.query(Challenge).count()
        split = Split(challenge=Challenge(slug=f"coco{n}", title="COCO"), name="val2014",
                      public=public)
        for name, refs in reference_sets:
            add_reference_set(session, split, name, refs)
        sub = Submission(team=Team(name=f"team {n}"), split=split, filename="r.json",
                         results=pack_json(results), num_captions=len(results))
        session.add(sub)
        session.flush()
        sub.advance(Status.VALIDATED)
        sub.advance(Status.QUEUED)
        return sub.id


