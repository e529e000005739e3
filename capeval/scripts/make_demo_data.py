"""Build the demo challenge data shipped in capeval/server/demo/ from COCO val2014.

    uv run python capeval/scripts/make_demo_data.py ../shared/data/coco-val2014

- val2014 (public split): the 1,000 images of the official fakecap demo, all their
  references; sample submission: the fakecap results.
- heldout (private split): the next 1,000 val2014 images in file order, 4 references
  each (the 5th held out); sample submission: the held-out human captions.

COCO captions are CC BY 4.0 (Lin et al. 2014; Chen et al. 2015).
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "python" / "capeval" / "server" / "demo"
ATTRIBUTION = ("COCO val2014 captions, CC BY 4.0: Lin et al., Microsoft COCO: Common Objects "
               "in Context (2014); Chen et al., Microsoft COCO Captions (2015)")


def write(name: str, value) -> None:
    data = json.dumps(value, ensure_ascii=False, separators=(",", ":")).encode()
    (OUT / name).write_bytes(gzip.compress(data, mtime=0))
    print(f"{name}: {len((OUT / name).read_bytes()):,} bytes")


def annotations(ids, by_image, limit=None) -> dict:
    anns = [a for i in ids for a in by_image[i][:limit]]
    return {"info": {"description": ATTRIBUTION}, "images": [{"id": i} for i in ids],
            "annotations": anns}


def main(data_dir: str) -> None:
    data = Path(data_dir)
    coco = json.loads((data / "captions_val2014.json").read_text())
    by_image: dict[int, list] = {}
    for ann in coco["annotations"]:
        by_image.setdefault(ann["image_id"], []).append(ann)
    fakecap = json.loads((data / "results_val2014_fakecap1000.json").read_text())
    val_ids = [r["image_id"] for r in fakecap]
    taken = set(val_ids)
    heldout_ids = [img["id"] for img in coco["images"] if img["id"] not in taken][:1000]
    OUT.mkdir(parents=True, exist_ok=True)
    write("captions_val2014.json.gz", annotations(val_ids, by_image))
    write("captions_heldout.json.gz", annotations(heldout_ids, by_image, limit=4))
    write("captions_val2014_fakecap_results.json.gz", fakecap)
    write("captions_heldout_human_results.json.gz",
          [{"image_id": i, "caption": by_image[i][4]["caption"]} for i in heldout_ids])


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/coco-val2014")
