"""Take queued messages straight from a subscription, without one executor wake-up per message.

rclpy's executor takes one message per ready subscription per wait, with ~0.3 ms of Python around each
wake-up on this machine. A callback that also takes whatever else is already queued (``take_message``, as
the executor itself does) handles a burst in one wake-up. Used by the recorder (raw CDR) and by the nodes
that receive several messages per action (heuristic, mcl).
"""

from __future__ import annotations

from typing import Any, List, Optional, Tuple

__all__ = ["take_queued"]


def take_queued(subscription, limit: Optional[int] = None, raw: bool = False) -> List[Tuple[Any, dict]]:
    """Take up to ``limit`` (None = all) queued messages of ``subscription`` now, oldest first.

    Returns ``(message, info)`` pairs: the message as bytes when ``raw`` (serialized CDR), else deserialized;
    ``info`` is rclpy's message-info dict (``source_timestamp``, ``received_timestamp``, sequence numbers).
    """
    taken: List[Tuple[Any, dict]] = []
    while limit is None or len(taken) < limit:
        with subscription.handle:
            msg = subscription.handle.take_message(subscription.msg_type, raw)
        if msg is None:
            break
        taken.append(msg)
    return taken
