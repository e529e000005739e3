"""The demo challenge `capeval serve` starts with on an empty database.

Two splits of 1,000 COCO val2014 images each (CC BY 4.0; built by
capeval/scripts/make_demo_data.py): `val2014`, public, the images of the official
fakecap demo with all their references; `heldout`, private, 1,000 other images with 4
references each. A team "demo" gets a token to sign in with, and the two sample
submissions (fakecap results; the held-out 5th human caption) are written beside the
database so there is something to upload at once.
"""

from __future__ import annotations

import gzip
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from capeval import io
from capeval.server.models import Challenge
from capeval.server.services import admin
from capeval.server.services.references import add_reference_set

DATA = Path(__file__).resolve().parent
SLUG = "coco-demo"
SAMPLES = ("captions_val2014_fakecap_results.json", "captions_heldout_human_results.json")


@dataclass(frozen=True)
class Demo:
    team_token: str
    admin_token: str
    samples: list[Path]


def _read(name: str) -> bytes:
    return gzip.decompress((DATA / f"{name}.gz").read_bytes())


def create_demo(sessions: sessionmaker[Session], samples_dir: Path) -> Demo | None:
    """Create the demo challenge, team and tokens if the database has no challenge yet;
    returns the tokens (shown once) and sample files, or None if there was one."""
    with sessions.begin() as session:
        if session.scalar(select(func.count(Challenge.id))):
            return None
        challenge = admin.create_challenge(
            session, SLUG, "COCO Captions (demo)",
            "Caption 1,000 COCO val2014 images (public split: per-image scores returned) "
            "and 1,000 held-out ones (private split: corpus scores only). Scored with "
            "BLEU-1..4, METEOR, ROUGE-L and CIDEr-D as the official COCO server does.")
        val = admin.add_split(session, challenge, "val2014", public=True,
                              daily_limit=None, total_limit=None)
        heldout = admin.add_split(session, challenge, "heldout", public=False,
                                  daily_limit=5, total_limit=20)
        add_reference_set(session, val, "c5", io.load_references(_read("captions_val2014.json")))
        add_reference_set(session, heldout, "c4",
                          io.load_references(_read("captions_heldout.json")))
        team = admin.create_team(session, "demo")
        team_token = admin.issue(session, team=team, label="demo")
        admin_token = admin.issue(session, admin=True, label="demo admin")
    samples_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in SAMPLES:
        path = samples_dir / name
        path.write_bytes(_read(name))
        paths.append(path)
    return Demo(team_token, admin_token, paths)
