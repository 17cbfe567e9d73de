"""The stamp rule of one input stream, free of ROS: which message stamps a consumer uses.
aicon_node applies it per measurement topic, aicon-vision to the camera's frames.

Stamps are integer nanoseconds. For each message, :meth:`StampGate.check` gives the stamp to
use (or None: drop the message) and an event:

* ``zero_stamp``: a zero stamp means "unstamped"; the receive time (on the consumer's clock)
  is used instead, and the message is accepted.
* ``duplicate``: a stamp equal to the last accepted one is dropped (a re-send; the consumer
  may answer it again without processing it twice).
* ``out_of_order``: a stamp older than the last accepted one is dropped.
* ``time_reset``: after ``reset_after`` older stamps in a row, the source is taken to have
  restarted its clock (an episode reset, a bag loop, a new driver): that stamp is accepted as
  the new time base, and the consumer resets what it built on the old one.
* ``ok``: any other stamp (newer than the last accepted one) is accepted.

Accepting a stamp ends a run of older ones.
"""

from __future__ import annotations


class StampGate:
    """The stamp rule above for one stream."""

    def __init__(self, reset_after: int = 5):
        self.reset_after = reset_after
        self.last_accepted: int | None = None
        self._older_in_a_row = 0

    def check(self, stamp_ns: int, receive_ns: int) -> tuple[int | None, str]:
        """Return (stamp to use or None if dropped, event)."""
        event = "ok"
        if stamp_ns == 0:
            stamp_ns, event = receive_ns, "zero_stamp"
        last = self.last_accepted
        if last is not None and stamp_ns <= last:
            if stamp_ns == last:
                return None, "duplicate"
            self._older_in_a_row += 1
            if self._older_in_a_row < self.reset_after:
                return None, "out_of_order"
            event = "time_reset"
        self._older_in_a_row = 0
        self.last_accepted = stamp_ns
        return stamp_ns, event

    def reset(self) -> None:
        """Forget the stream's past: the next stamp is accepted whatever it is."""
        self.last_accepted = None
        self._older_in_a_row = 0
