"""When the plant may send its first sample: every reader it has matched has matched it back.

A writer learns of a reader from the reader's announcement, which can reach it
before the writer's own announcement reaches the reader; a volatile reader
misses what is sent in between. So the plant waits ``settle_time`` before its
first sample. It counts that time per participant (a process's DDS side),
from the first moment it saw a reader of that participant on one of its
topics. A participant whose reader has been there that long knows all the
plant's writers, which are created with the plant and announced together: a
reader it creates later matches them at once, before the plant can even see
it. So the orchestrator's ``y_history`` reader, created only once its
stranger check has passed, costs no second settle, while a reader of a
participant that comes late still gets the whole wait.
"""
from __future__ import annotations

#: Stands for the readers a writer has matched that the graph API does not list yet: settled like a participant
#: seen for the first time when that was first noticed.
UNLISTED = b"unlisted"


def participant_of(info) -> bytes:
    """The participant of a graph-API endpoint info: its GUID prefix, the first 12 bytes of the endpoint's gid
    (DDS/RTPS: a 16-byte GUID, the participant's prefix then the entity's id)."""
    return bytes(info.endpoint_gid[:12])


class ReaderSettle:
    """Tells whether the readers listed now have all settled.

    Parameters
    ----------
    settle_s : float
        Seconds a participant must have had a reader listed before its readers count as matched both ways.
    """

    def __init__(self, settle_s: float):
        self.settle_s = settle_s
        self.first_seen: dict[bytes, float] = {}  # participant -> when one of its readers was first listed

    def settled(self, now: float, participants) -> bool:
        """Note the participants of the readers listed at ``now`` (``time.monotonic()``, one entry per reader);
        whether each has been seen for ``settle_s`` at least."""
        for p in participants:
            self.first_seen.setdefault(p, now)
        return all(now - self.first_seen[p] >= self.settle_s for p in participants)
