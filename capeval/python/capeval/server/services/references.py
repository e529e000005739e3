"""Loading reference sets into a split."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence

from sqlalchemy.orm import Session

from capeval.server.models import ReferenceSet, Split, pack_json


def add_reference_set(session: Session, split: Split, name: str,
                      captions: Mapping[int, Sequence[str]]) -> ReferenceSet:
    """Store {image_id: [caption, ...]} as the split's reference set `name` (e.g. "c5")."""
    if not captions:
        raise ValueError(f"reference set {name!r} has no images")
    empty = [image_id for image_id, caps in captions.items() if not caps]
    if empty:
        raise ValueError(f"reference set {name!r}: images without captions: {empty[:5]}")
    packed = pack_json({str(int(i)): list(caps) for i, caps in captions.items()})
    row = ReferenceSet(split=split, name=name, captions=packed, num_images=len(captions),
                       refs_per_image=max(len(c) for c in captions.values()),
                       checksum=hashlib.sha256(packed).hexdigest())
    session.add(row)
    return row
