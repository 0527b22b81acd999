"""One verdict per simulated grasp, with the reason it holds or fails."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class Reason(str, Enum):
    """Why a grasp succeeded or failed, in protocol order."""

    INVALID_POSE = "invalid_pose"  # NaN/inf entries, R not a rotation, bad last row
    COLLISION_AT_START = "collision_at_start"  # open hand hits the exact mesh; not simulated
    NOTHING_BETWEEN_FINGERS = "nothing_between_fingers"  # closing fingers hold nothing
    DROPPED_DURING_LIFT = "dropped_during_lift"
    DROPPED_DURING_SHAKE = "dropped_during_shake"
    UNSTABLE = "unstable"  # object velocity blew up (solver explosion, deep penetration)
    SUCCESS = "success"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class Verdict:
    """Outcome of one grasp.

    Attributes:
        index: position of the grasp in the input batch.
        reason: the outcome; `success` is the only holding one.
    """

    index: int
    reason: Reason

    @property
    def success(self) -> bool:
        return self.reason is Reason.SUCCESS

    def as_row(self) -> dict[str, object]:
        """`{"index", "success", "reason"}` for a CSV row or DataFrame record."""
        return {"index": self.index, "success": self.success, "reason": self.reason.value}
