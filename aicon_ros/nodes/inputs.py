"""Input handling of aicon_node, free of ROS: measurement messages -> one flat set of the
model's channels per control tick (:class:`MeasurementSet`).

The message adapter (:func:`aicon_ros.messages.measurement_values`) turns each message into
plain values, which :meth:`MeasurementAssembler.add` takes (aicon_node and the offline re-filter
alike); everything that decides whether a value is used lives here so that it is unit-testable
without DDS. Visual and camera objects go through one table-driven intake (their channels:
:data:`aicon_ros.messages.OBJECT_CHANNELS`).

Rules (documented in docs/design.md, section "aicon_node"):

* **Stamps** (per topic): :mod:`aicon_ros.stamps`' rule, the receive time on the node clock
  standing in for a zero stamp; each event but ``ok`` is counted. On a duplicate the node
  repeats the command it already sent for that stamp (a lock-step sender re-sends only when
  that command was lost). On a ``time_reset`` every topic's buffered entries are dropped, the
  other topics' gates start afresh and the node resets the filter.
* **Sighting** (E4): an object's ``visible`` flag is its channel ``<object>/visible`` (1 seen,
  0 not), valid whenever the message lists the object.
* **Values** (per channel): non-finite -> channel invalid this step (``non_finite``); outside its
  physical range (speed, rates, bearing beyond 2*pi, visual angle outside (0, pi]) -> invalid
  (``out_of_range``); a message with more objects than ``max_objects`` is dropped whole
  (``oversize``). Bearings within 2*pi are wrapped to (-pi, pi] (the core's
  :func:`~aicon_ros.core.gaussian.wrap_angle`). A rejected channel never poisons
  the other channels of the same message.
* **Sets**: the channels of one control tick are those with one stamp. A set is complete when
  every required topic has delivered that stamp; optional topics contribute their newest entry not
  newer than the tick's stamp. Every entry is used at most once: taken into a set, or
  discarded with the set when it is too old to act on.
* **Held topics** (``held``; aicon_node's ``trigger: visual``: ``velocity`` and
  ``target/velocity``, sensors with their own rate and clock): they never complete a set and
  are not consumed; the set's stamp is that of the other required topics (the visual
  measurements). Each of their channels is sampled at that stamp from the accepted messages
  (:func:`sample_at`): interpolated linearly between the newest message not newer and the oldest
  one newer than the stamp when both lie within ``max_age_ns`` of it, else the one of the two
  nearer in stamp within ``max_age_ns``, else the channel is invalid for this tick (counted
  ``no_sample``). An interpolated variance is the same linear blend (never smaller than the
  smaller of the two). A sample may serve several ticks (a camera faster than the odometry).
* **Timeout** (:class:`InputWatchdog`): no message on a required topic for ``input_timeout`` ->
  one zero command per tick until the robot has stopped (measured speed below ``stop_speed`` or
  ``stop_ticks`` zero commands), then silence; control resumes when all required inputs are fresh.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from aicon_ros.core.gaussian import wrap_angle
from aicon_ros.messages import (
    CAMERA,
    OBJECT_CHANNELS,
    TARGET_VELOCITY,
    TOPICS,
    VELOCITY,
    VISUAL,
    CameraObject,
    VisualObject,
    object_prefix,
)
from aicon_ros.stamps import StampGate

# Counter names (also the keys shown in diagnostics).
REJECT_REASONS = (
    "non_finite",
    "out_of_range",
    "oversize",
    "out_of_order",
    "duplicate",
    "no_sample",
    "malformed",
)
HELD_HISTORY = 32  # messages kept per held topic (0.64 s of odometry at 50 Hz)


@dataclass(frozen=True)
class InputLimits:
    """Physical plausibility bounds; anything beyond is a sensor fault, not a measurement."""

    max_speed: float = 100.0  # m/s, per velocity component (robot and target)
    max_yaw_rate: float = 100.0  # rad/s
    max_angle_rate: float = 100.0  # rad/s, bearing / visual-angle / edge rates
    max_objects: int = 64  # objects per visual or camera message


_WRAPPED = ("theta",)  # bearings: wrapped to (-pi, pi] before the range check


def _object_checks(lim: InputLimits) -> dict:
    """Physical range per object channel (scalars arrive as floats, pairs as arrays)."""

    def rate(a):
        return abs(float(a)) <= lim.max_angle_rate

    return {
        "theta": lambda a: abs(float(a)) <= math.pi,
        "phi": lambda a: 0.0 < float(a) <= math.pi,
        "theta_dot": rate,
        "phi_dot": rate,
        "edges": lambda a: bool(np.all(np.abs(a) <= 2 * math.pi)),
        "edges_dot": lambda a: bool(np.all(np.abs(a) <= lim.max_angle_rate)),
    }


def topic_of(channel: str) -> str | None:
    """The measurement topic that carries a core channel (None: none of ours)."""
    if channel == "vel":
        return VELOCITY
    if channel == "target/vel":
        return TARGET_VELOCITY
    name = channel.rsplit("/", 1)[-1]
    for topic, chans in OBJECT_CHANNELS.items():
        if "/" in channel and any(ch.name == name for ch in chans):
            return topic
    return None


def required_topics_for(channels) -> tuple[str, ...]:
    """Topics a complete measurement set needs: those carrying the model's channels."""
    used = {topic_of(ch) for ch in channels}
    return tuple(t for t in TOPICS if t in used)


@dataclass
class _Entry:
    """Channel values parsed from one accepted message, and the noise variances it reported
    (channel -> value or array, NaN where unknown)."""

    values: dict[str, np.ndarray]
    valid: dict[str, bool]
    var: dict[str, object] = field(default_factory=dict)


@dataclass
class TopicState:
    gate: StampGate
    counts: Counter = field(default_factory=Counter)
    entries: dict[int, _Entry] = field(default_factory=dict)  # stamp -> entry, unconsumed
    last_receive_ns: int | None = None  # node clock, last accepted message
    last_stamp_ns: int | None = None


def _blend(a, b, w: float):
    """(1 - w) * a + w * b for floats and arrays."""
    return (1.0 - w) * np.asarray(a, dtype=np.float64) + w * np.asarray(b, dtype=np.float64)


def sample_at(entries: dict[int, _Entry], stamp: int, max_age_ns: int) -> _Entry:
    """One held topic's channels at ``stamp`` from its messages ``entries`` (stamp -> entry):
    per channel, interpolated between the newest valid entry not newer than ``stamp`` and the
    oldest valid one newer, when both are within ``max_age_ns`` of it; else the nearer of the
    two within ``max_age_ns``; else not valid (the rule of "Held topics" above)."""
    out = _Entry({}, {})
    names = {n for e in entries.values() for n, ok in e.valid.items() if ok}
    for name in names:
        before = after = None
        for s, e in entries.items():
            if not e.valid.get(name):
                continue
            if s <= stamp:
                if before is None or s > before:
                    before = s
            elif after is None or s < after:
                after = s
        near_b = before is not None and stamp - before <= max_age_ns
        near_a = after is not None and after - stamp <= max_age_ns
        if near_b and near_a and before != stamp:
            eb, ea = entries[before], entries[after]
            w = (stamp - before) / (after - before)
            out.values[name] = _blend(eb.values[name], ea.values[name], w)
            if name in eb.var or name in ea.var:  # NaN (not reported) stays NaN
                out.var[name] = _blend(eb.var.get(name, math.nan), ea.var.get(name, math.nan), w)
        elif near_b or near_a:
            use = before if near_b and (not near_a or stamp - before <= after - stamp) else after
            e = entries[use]
            out.values[name] = e.values[name]
            if name in e.var:
                out.var[name] = e.var[name]
        else:
            out.valid[name] = False
            continue
        out.valid[name] = True
    return out


class MeasurementSet(NamedTuple):
    """One control tick's measurements, flat in the channel table's order (one array each
    crosses into the compiled step, not one per channel): ``z`` the values of every channel
    concatenated (zeros where invalid), ``var`` their reported noise variances (NaN: none),
    ``valid`` one flag per channel, ``stamp`` the stamp answered (None: nothing new).
    :func:`aicon_ros.nodes.runtime.channel_dicts` reads it as the core's channel dicts."""

    z: np.ndarray
    var: np.ndarray
    valid: np.ndarray
    stamp: int | None


class MeasurementAssembler:
    """Collects measurements per topic and stamp; hands out complete channel sets.

    ``channels`` is the model's channel table (name -> size, see docs/design.md; a channel of
    size 1 is a scalar). Every set has exactly these channels in this order, invalid ones
    zero and not valid, so the jitted step never retraces. ``held``: required or optional
    topics sampled at each set's stamp instead of completing sets ("Held topics" above), within
    ``max_age_ns`` of it.
    """

    def __init__(
        self,
        channels: dict[str, int],
        required_topics: tuple[str, ...] = (VELOCITY, VISUAL),
        limits: InputLimits | None = None,
        reset_after: int = 5,
        max_pending: int = 8,
        held: tuple[str, ...] = (),
        max_age_ns: int = 100_000_000,
    ):
        self.channels = tuple((k, int(n)) for k, n in channels.items())
        self.shapes = {k: (() if n == 1 else (n,)) for k, n in self.channels}
        self._slots = {}  # channel -> (index, start, end) in a set's arrays
        offset = 0
        for i, (k, n) in enumerate(self.channels):
            self._slots[k] = (i, offset, offset + n)
            offset += n
        self._size = offset
        self.required = tuple(required_topics)
        self.held = tuple(held)
        self.max_age_ns = int(max_age_ns)
        # the topics whose common stamp makes a set (all required ones without held topics)
        self.set_topics = tuple(t for t in self.required if t not in self.held)
        if not self.set_topics:
            raise ValueError(f"no required topic left to complete a set: required "
                             f"{list(self.required)}, held {list(self.held)}")
        self.limits = limits or InputLimits()
        self._object_checks = _object_checks(self.limits)
        self.max_pending = max_pending
        self.topics = {t: TopicState(StampGate(reset_after)) for t in TOPICS}
        self.time_resets = 0  # the node resets the filter when this changes
        self.last_velocity: np.ndarray | None = None  # newest valid robot velocity
        self.last_velocity_receive_ns: int | None = None

    # ---- intake -------------------------------------------------------------------------

    def _accept(self, topic: str, stamp_ns: int, receive_ns: int) -> int | None:
        ts = self.topics[topic]
        stamp, event = ts.gate.check(int(stamp_ns), int(receive_ns))
        if event != "ok":
            ts.counts[event] += 1
        if stamp is None:
            return None
        if event == "time_reset":
            self.time_resets += 1
            for other in self.topics.values():  # everything buffered belongs to the old clock
                other.entries.clear()
                if other is not ts:
                    other.gate.reset()
        ts.counts["accepted"] += 1
        ts.last_receive_ns = int(receive_ns)
        ts.last_stamp_ns = stamp
        return stamp

    def _store(self, topic: str, stamp: int, entry: _Entry) -> None:
        entries = self.topics[topic].entries
        entries[stamp] = entry
        keep = HELD_HISTORY if topic in self.held else self.max_pending
        while len(entries) > keep:  # a topic nobody pairs with must not grow forever
            del entries[min(entries)]

    def _put(self, topic, entry, name, value, ok_range) -> None:
        """Validate one channel value; record it in ``entry`` if it belongs to the model."""
        shape = self.shapes.get(name)
        if shape is None:
            return
        if shape == () and isinstance(value, float):
            # Scalar channel (most of them): plain-float checks, several times cheaper than
            # numpy's on the latency path.
            finite = math.isfinite(value)
            arr = np.array(value)
        else:
            arr = np.asarray(value, dtype=np.float64).reshape(shape)
            finite = bool(np.all(np.isfinite(arr)))
        counts = self.topics[topic].counts
        if not finite:
            counts["non_finite"] += 1
            entry.valid[name] = False
            return
        if not ok_range(value if shape == () and isinstance(value, float) else arr):
            counts["out_of_range"] += 1
            entry.valid[name] = False
            return
        entry.values[name] = arr
        entry.valid[name] = True

    def add_velocity(self, stamp_ns: int, receive_ns: int, vx: float, vy: float, wz: float,
                     var=None):
        """Robot body velocity (topic ``velocity``) and, when the message reports them (Odometry
        covariance), the variances of its components (NaN: not reported); returns the stamp
        used or None."""
        stamp = self._accept(VELOCITY, stamp_ns, receive_ns)
        if stamp is None:
            return None
        lim = self.limits
        entry = _Entry({}, {})

        def ok(a):
            return abs(a[0]) <= lim.max_speed and abs(a[1]) <= lim.max_speed and abs(
                a[2]) <= lim.max_yaw_rate

        self._put(VELOCITY, entry, "vel", [vx, vy, wz], ok)
        if var is not None:
            entry.var["vel"] = np.asarray(var, dtype=np.float64)
        if entry.valid.get("vel"):
            self.last_velocity = entry.values["vel"]
            self.last_velocity_receive_ns = int(receive_ns)
        self._store(VELOCITY, stamp, entry)
        return stamp

    def add_target_velocity(self, stamp_ns: int, receive_ns: int, vx: float, vy: float):
        """E3: target velocity in the robot body frame (topic ``target/velocity``)."""
        stamp = self._accept(TARGET_VELOCITY, stamp_ns, receive_ns)
        if stamp is None:
            return None
        lim = self.limits
        entry = _Entry({}, {})
        self._put(TARGET_VELOCITY, entry, "target/vel", [vx, vy],
                  lambda a: bool(np.all(np.abs(a) <= lim.max_speed)))
        self._store(TARGET_VELOCITY, stamp, entry)
        return stamp

    def add_objects(self, topic: str, stamp_ns: int, receive_ns: int, objects):
        """Objects of a visual or camera message (``topic`` VISUAL or CAMERA); each object's
        channels as :data:`aicon_ros.messages.OBJECT_CHANNELS` lists them."""
        if len(objects) > self.limits.max_objects:
            self.topics[topic].counts["oversize"] += 1
            return None
        stamp = self._accept(topic, stamp_ns, receive_ns)
        if stamp is None:
            return None
        entry = _Entry({}, {})
        seen = set()
        for ob in objects:
            prefix = object_prefix(int(ob.kind), int(ob.object_id))
            if prefix is None or prefix in seen:
                continue
            seen.add(prefix)
            sighting = f"{prefix}/visible"  # E4: the visible flag is a channel of its own
            if sighting in self.shapes:
                entry.values[sighting] = np.array(1.0 if ob.visible else 0.0)
                entry.valid[sighting] = True
            for ch in OBJECT_CHANNELS[topic]:
                name = f"{prefix}/{ch.name}"
                if not ob.visible:
                    if name in self.shapes:
                        entry.valid[name] = False
                    continue
                if len(ch.fields) == 1:
                    value, var = getattr(ob, ch.fields[0]), getattr(ob, ch.variance)
                else:  # a pair shares the one variance its message carries
                    value = [getattr(ob, f) for f in ch.fields]
                    var = [getattr(ob, ch.variance)] * len(ch.fields)
                if ch.name in _WRAPPED and math.isfinite(value) and abs(value) <= 2 * math.pi:
                    value = wrap_angle(value)  # within one extra turn; beyond that: garbage
                self._put(topic, entry, name, value, self._object_checks[ch.name])
                entry.var[name] = var
        self._store(topic, stamp, entry)
        return stamp

    def add_visual(self, stamp_ns: int, receive_ns: int, objects: list[VisualObject]):
        """Visual measurements of several objects (topic ``visual_measurements``)."""
        return self.add_objects(VISUAL, stamp_ns, receive_ns, objects)

    def add_camera(self, stamp_ns: int, receive_ns: int, objects: list[CameraObject]):
        """E5: edge bearings and rates per object (topic ``camera_measurements``)."""
        return self.add_objects(CAMERA, stamp_ns, receive_ns, objects)

    def add(self, topic: str, stamp_ns: int, receive_ns: int, values):
        """One message on ``topic`` as :func:`aicon_ros.messages.measurement_values` gives it."""
        if topic == VELOCITY:
            return self.add_velocity(stamp_ns, receive_ns, *values)
        if topic == TARGET_VELOCITY:
            return self.add_target_velocity(stamp_ns, receive_ns, *values)
        return self.add_objects(topic, stamp_ns, receive_ns, values)

    # ---- sets ---------------------------------------------------------------------------

    def complete_stamp(self) -> int | None:
        """Newest stamp that every required topic has delivered and nobody consumed yet."""
        common = None
        for t in self.set_topics:
            stamps = set(self.topics[t].entries)
            common = stamps if common is None else common & stamps
            if not common:
                return None
        return max(common) if common else None

    def pending_stamp(self) -> int | None:
        """Oldest unconsumed stamp on any required topic (a set that may still complete)."""
        stamps = [s for t in self.set_topics for s in self.topics[t].entries]
        return min(stamps) if stamps else None

    def _consume(self, stamp: int | None):
        """Newest entry <= ``stamp`` per topic (None: newest), consuming everything up to the
        answered stamp. Returns (entries, answered_stamp or None)."""
        chosen = []
        answered = None
        for topic, ts in self.topics.items():
            if topic in self.held:  # sampled at the stamp by take(), never consumed
                continue
            usable = [s for s in ts.entries if stamp is None or s <= stamp]
            if not usable:
                continue
            s = max(usable)
            chosen.append(ts.entries[s])
            answered = s if answered is None else max(answered, s)
        cut = answered if stamp is None else stamp
        if cut is not None:
            for topic, ts in self.topics.items():
                if topic in self.held:
                    continue
                for s in [s for s in ts.entries if s <= cut]:
                    del ts.entries[s]
        return chosen, answered

    def take(self, stamp: int | None = None) -> MeasurementSet:
        """The set of the newest entry <= ``stamp`` per topic (``None``: the newest entries, for
        timer-driven ticks), consuming every entry up to the answered stamp; its ``stamp`` is
        None when nothing new was available."""
        z = np.zeros(self._size)
        var = np.full(self._size, np.nan)
        valid = np.zeros(len(self.channels), dtype=bool)
        entries, answered = self._consume(stamp)
        if self.held and answered is not None:
            for topic in self.held:
                ts = self.topics[topic]
                if not ts.entries:
                    continue
                entry = sample_at(ts.entries, answered, self.max_age_ns)
                if not any(entry.valid.values()):
                    ts.counts["no_sample"] += 1
                entries.append(entry)
        for entry in entries:
            for name, ok in entry.valid.items():
                if ok:
                    i, a, b = self._slots[name]
                    z[a:b] = entry.values[name].ravel()
                    valid[i] = True
                    if name in entry.var:
                        var[a:b] = entry.var[name]
        return MeasurementSet(z, var, valid, answered)

    def discard(self, stamp: int | None = None) -> int | None:
        """Consume what :meth:`take` would, without building the set (a set too old to act
        on); returns the stamp it would have answered."""
        return self._consume(stamp)[1]

    # ---- bookkeeping --------------------------------------------------------------------

    def oldest_required_receive_ns(self) -> int | None:
        """Receive time of the stalest required topic (None until every one has delivered)."""
        times = [self.topics[t].last_receive_ns for t in self.required]
        if any(t is None for t in times):
            return None
        return min(times)

    def reject_counts(self) -> dict[str, dict[str, int]]:
        return {t: dict(ts.counts) for t, ts in self.topics.items() if ts.counts}


class InputWatchdog:
    """Input timeout state machine, evaluated once per control tick.

    States: ``waiting`` (no complete data yet: silent), ``active`` (control), ``stopping``
    (inputs stale: zero commands), ``quiet`` (stopped: silent). :meth:`tick` returns what the tick
    must do: ``"control"``, ``"zero"`` or ``"silent"``.
    """

    def __init__(self, timeout_s: float, stop_speed: float = 0.01, stop_ticks: int = 10):
        self.configure(timeout_s, stop_speed, stop_ticks)
        self.state = "waiting"
        self.zero_ticks = 0
        self.timeouts = 0  # how many times the inputs went stale
        self._stopping_since_ns: int | None = None

    def reset(self) -> None:
        """Back to ``waiting`` (a managed node's activation): silent until inputs are fresh."""
        self.state = "waiting"
        self.zero_ticks = 0
        self._stopping_since_ns = None

    def configure(self, timeout_s: float, stop_speed: float, stop_ticks: int) -> None:
        """Set the timeout (seconds, kept in ns), stop speed and stop ticks; the state stays."""
        self.timeout_ns = int(timeout_s * 1e9)
        self.stop_speed = stop_speed
        self.stop_ticks = stop_ticks

    def is_stale(self, now_ns: int, oldest_receive_ns: int | None) -> bool:
        return oldest_receive_ns is None or now_ns - oldest_receive_ns > self.timeout_ns

    def tick(self, now_ns: int, oldest_receive_ns: int | None,
             velocity: np.ndarray | None = None, velocity_receive_ns: int | None = None) -> str:
        """Advance the state machine; ``velocity`` is the newest measured robot velocity."""
        if not self.is_stale(now_ns, oldest_receive_ns):
            self.state = "active"
            self.zero_ticks = 0
            return "control"
        if self.state == "waiting" or self.state == "quiet":
            return "silent"
        if self.state == "active":
            self.state = "stopping"
            self.timeouts += 1
            self.zero_ticks = 0
            self._stopping_since_ns = now_ns
        # stopping: stopped once a velocity measured after the stop began is ~0, or after N ticks
        measured_stop = (
            velocity is not None
            and velocity_receive_ns is not None
            and self._stopping_since_ns is not None
            and velocity_receive_ns > self._stopping_since_ns
            and float(np.linalg.norm(velocity[:2])) < self.stop_speed
            and abs(float(velocity[2])) < self.stop_speed
        )
        if measured_stop or self.zero_ticks >= self.stop_ticks:
            self.state = "quiet"
            return "silent"
        self.zero_ticks += 1
        return "zero"
