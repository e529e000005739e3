"""Imported by the scoring fork server alone (`isolation.PRELOAD`): checksums METEOR's
resources there once, so that each job's process, forked from it, finds the checksum
cached instead of hashing the 62 MB paraphrase table again (about 0.1 s a job).

Only the checksum (Python's hashlib): nothing here may start threads, since the fork
server forks every job's process from its one thread.
"""

import contextlib

from capeval.meteor_resources import MeteorResources, MeteorResourcesError

# Missing resources are not this module's to report: a job that needs METEOR says so.
with contextlib.suppress(MeteorResourcesError, OSError):
    MeteorResources.find(None).checksum()
