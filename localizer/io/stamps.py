"""Per-stream stamp order, shared by every reader of recordings (the dataset folder and
rosbag2): a message whose stamp is not after the previous KEPT message of its stream (a
duplicated or an out-of-order stamp, as the time faults of a recording give) is dropped
and reported, never handed on — so nothing downstream integrates backwards.

A gap is just missing messages: nothing to drop. Note the rule's one consequence: after a
stamp that jumps far ahead, every following message older than it is dropped too (the
reader cannot know which of the two is wrong; the later ones are "out of order" against
what was already handed on).
"""

from __future__ import annotations

from collections.abc import Sequence

DUPLICATED = "duplicated stamp"
OUT_OF_ORDER = "stamp out of order"
MAX_LISTED = 5  # dropped messages listed one by one per stream and reason


class StampOrder:
    """One stream's screen: :meth:`accept` each message's (index, stamp) in file order."""

    def __init__(self) -> None:
        self.last: int | float | None = None
        self.dropped: dict[str, list[int]] = {}

    def accept(self, index: int, stamp: int | float) -> bool:
        """Whether the message is kept (its stamp is after the last kept one)."""
        if self.last is not None and stamp <= self.last:
            reason = DUPLICATED if stamp == self.last else OUT_OF_ORDER
            self.dropped.setdefault(reason, []).append(index)
            return False
        self.last = stamp
        return True

    def counts(self) -> dict[str, int]:
        """Dropped messages by reason (empty when none)."""
        return {reason: len(idx) for reason, idx in self.dropped.items()}

    def reports(self, name: str, noun: str = "message") -> list[str]:
        """One line per reason: ``"NAME: NOUNs 3, 7 and 2 more dropped (REASON)"``."""
        return [drop_report(name, idx, reason, noun) for reason, idx in self.dropped.items()]


def drop_report(name: str, indices: Sequence[int], reason: str, noun: str = "message") -> str:
    """``"imu0/data.csv: rows 1203, 1204 dropped (duplicated stamp)"``: at most
    :data:`MAX_LISTED` listed, then a count of the rest."""
    shown = ", ".join(str(i) for i in indices[:MAX_LISTED])
    more = f" and {len(indices) - MAX_LISTED} more" if len(indices) > MAX_LISTED else ""
    plural = noun if len(indices) == 1 else noun + "s"
    return f"{name}: {plural} {shown}{more} dropped ({reason})"
