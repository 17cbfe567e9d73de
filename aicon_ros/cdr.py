"""aicon_node's messages as CDR bytes, free of ROS: the measurement messages read straight into
the plain values :func:`aicon_ros.messages.measurement_values` gives, and the command messages
written from their values, so the hot path builds no rclpy message objects (converting one
costs 0.2-0.36 ms after the node sat idle between ticks, measured 2026-12-23; these functions
a few tens of µs).

Wire format: the 4-byte encapsulation header (``00 01``: little endian CDR, ``00 00``: big
endian), then the fields in .msg order, each aligned to its size counted from the end of that
header (float64 to 8, uint32 to 4); a string is a uint32 length (with the NUL) and its bytes, a
sequence a uint32 count and its elements. Anything else (XCDR2, a truncated or malformed
message) raises :class:`CdrError`; the node then falls back to rclpy's own conversion or drops
the message.

* :func:`read_measurement` ``(topic, data, odometry)`` -> ``(stamp ns, values, child frame)``;
  ``values`` exactly as ``measurement_values`` gives them for the same message (TwistStamped
  or nav_msgs/Odometry on ``velocity``, VisualMeasurementArray, CameraMeasurementArray).
* :class:`CommandWriter` ``(actuation, stamped, frame_id)``: :meth:`CommandWriter.pack`
  ``(values, stamp ns)`` -> the bytes of a TwistStamped (Twist unstamped), AccelStamped or
  aicon_msgs/WheelCommandStamped.
"""

from __future__ import annotations

import struct

from aicon_ros.messages import (
    CAMERA,
    NS_PER_S,
    OBJECT_FLOAT_FIELDS,
    PLAIN_OBJECT,
    TARGET_VELOCITY,
    VELOCITY,
    VISUAL,
    twist_covariance_variances,
)


class CdrError(ValueError):
    """Bytes this module does not read (not plain CDR, truncated, malformed)."""


_STRUCTS: dict[str, struct.Struct] = {}


def _s(fmt: str) -> struct.Struct:
    st = _STRUCTS.get(fmt)
    if st is None:
        st = _STRUCTS[fmt] = struct.Struct(fmt)
    return st


class _Reader:
    __slots__ = ("buf", "pos", "e")

    def __init__(self, data):
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError("not plain CDR (encapsulation 00 00 or 00 01)")
        self.buf = data
        self.pos = 4
        self.e = "<" if data[1] == 1 else ">"

    def _take(self, fmt: str, size: int, align: int):
        pad = (self.pos - 4) % align
        if pad:
            self.pos += align - pad
        try:
            out = _s(self.e + fmt).unpack_from(self.buf, self.pos)
        except struct.error as exc:
            raise CdrError(f"truncated at byte {self.pos}") from exc
        self.pos += size
        return out

    def stamp_ns(self) -> int:
        sec, nsec = self._take("iI", 8, 4)
        return sec * NS_PER_S + nsec

    def string(self) -> str:
        (n,) = self._take("I", 4, 4)
        end = self.pos + n
        if n == 0 or end > len(self.buf):
            raise CdrError(f"bad string at byte {self.pos}")
        raw = bytes(self.buf[self.pos:end - 1])
        self.pos = end
        return raw.decode("utf-8", errors="replace")

    def header(self) -> int:
        stamp = self.stamp_ns()
        self.string()  # frame_id: not used
        return stamp

    def u32(self) -> int:
        return self._take("I", 4, 4)[0]

    def u8(self) -> int:
        return self._take("B", 1, 1)[0]

    def f64(self, n: int) -> tuple:
        return self._take(f"{n}d", 8 * n, 8)


def _twist_stamped(r: _Reader):
    stamp = r.header()
    lx, ly, _lz, _ax, _ay, az = r.f64(6)
    return stamp, (lx, ly, az)


def _odometry(r: _Reader):
    stamp = r.header()
    child = r.string()
    r.f64(7 + 36)  # pose and its covariance
    lx, ly, _lz, _ax, _ay, az = r.f64(6)
    cov = r.f64(36)
    return stamp, (lx, ly, az, twist_covariance_variances(cov)), child


def _objects(r: _Reader, topic: str):
    stamp = r.header()
    count = r.u32()
    if count > len(r.buf):  # more items than bytes: garbage, not a size to allocate
        raise CdrError(f"sequence of {count} items in {len(r.buf)} bytes")
    cls, n = PLAIN_OBJECT[topic], len(OBJECT_FLOAT_FIELDS[topic])
    items = []
    for _ in range(count):
        r.header()
        object_id, kind, visible = r.u32(), r.u8(), r.u8()
        items.append(cls(object_id, kind, bool(visible), *r.f64(n)))
    return stamp, items


def read_measurement(topic: str, data, odometry: bool = False):
    """(stamp ns, plain values, child frame or None) of one measurement message's bytes:
    ``velocity`` (TwistStamped, or nav_msgs/Odometry with ``odometry``), ``target/velocity``
    (TwistStamped), ``visual_measurements``, ``camera_measurements``; CdrError if unreadable."""
    r = _Reader(data)
    if topic == VELOCITY and odometry:
        return _odometry(r)
    if topic == VELOCITY:
        return (*_twist_stamped(r), None)
    if topic == TARGET_VELOCITY:
        stamp, (vx, vy, _wz) = _twist_stamped(r)
        return stamp, (vx, vy), None
    if topic in (VISUAL, CAMERA):
        return (*_objects(r, topic), None)
    raise CdrError(f"no reader for topic {topic!r}")


class CommandWriter:
    """The CDR bytes of one command message type, the layout built once (little endian)."""

    def __init__(self, actuation: str, stamped: bool = True, frame_id: str = "base_link"):
        n = 2 if actuation == "diffdrive" else 6
        self._n = n
        self._stamped = bool(stamped)
        head = bytearray(b"\x00\x01\x00\x00")
        if stamped:
            name = frame_id.encode() + b"\x00"
            head += b"\x00" * 8 + struct.pack("<I", len(name)) + name
            head += b"\x00" * ((-(len(head) - 4)) % 8)  # the float64s start 8-aligned
        self._buf = bytearray(head) + bytearray(8 * n)
        self._values_at = len(head)
        self._values = _s(f"<{n}d")
        self._stamp = _s("<iI")
        # which message fields the command's values go to: (vx, vy, wz) -> linear x, y and
        # angular z of a twist / accel; two wheel speeds as they are
        self._slots = (0, 1, 5) if n == 6 else (0, 1)

    def pack(self, values, stamp_ns: int = 0) -> bytes:
        fields = [0.0] * self._n
        for slot, v in zip(self._slots, values, strict=True):
            fields[slot] = float(v)
        self._values.pack_into(self._buf, self._values_at, *fields)
        if self._stamped:
            self._stamp.pack_into(self._buf, 4, *divmod(int(stamp_ns), NS_PER_S))
        return bytes(self._buf)
