"""rosbag2 (version 9, MCAP storage) writer: a thin wrapper around `rosbags.rosbag2.Writer`.

What it adds to rosbags:
- zstd chunk compression, `ros2msg` schemas from our type store (aicon_msgs included);
- `ros_distro: jazzy` in metadata.yaml and in the MCAP's embedded rosbag2 metadata
  (rosbags writes `rosbags`);
- real offered QoS profiles per topic;
- chunks closed at least every `flush_interval_s` and flushed to disk, so a recorder killed
  with SIGKILL loses at most that much (see `repair.py`);
- the log-time rule: header stamp where there is one (or the first element's of a leading
  sequence of stamped messages: /tf), else the receive time (`log_time_ns`).
Pure Python, no rclpy.
"""

from __future__ import annotations

import os
import struct
import time
from io import StringIO
from pathlib import Path
from typing import Iterable, Sequence

from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML

from .typestore import build_typestore

ROS_DISTRO = 'jazzy'
DEFAULT_FLUSH_INTERVAL_S = 1.0
# The first field types whose first 8 CDR bytes are a builtin_interfaces/Time.
_STAMP_FIRST_TYPES = ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')
_TIME_LE = struct.Struct('<iI')
_TIME_BE = struct.Struct('>iI')


def stamp_first(typestore: Typestore, msgtype: str) -> bool:
    """True when the message's CDR payload starts with a time stamp (Header or Time first)."""
    fields = typestore.get_msgdef(msgtype).fields
    if not fields:
        return False
    _, (_, sub) = fields[0]
    return isinstance(sub, str) and sub in _STAMP_FIRST_TYPES


def stamp_offset(typestore: Typestore, msgtype: str) -> int | None:
    """Byte offset of the stamp the log time is read from: 4 for a Header-first (or
    Time-first) type; 8 for a type whose first field is a sequence of such messages (its first
    element's stamp, after the uint32 length: tf2_msgs/TFMessage, MarkerArray); else None."""
    if stamp_first(typestore, msgtype):
        return 4
    fields = typestore.get_msgdef(msgtype).fields
    if not fields:
        return None
    _, (kind, sub) = fields[0]
    if kind.name != 'SEQUENCE':
        return None
    (inner_kind, inner), _bound = sub
    if inner_kind.name == 'NAME' and stamp_first(typestore, inner):
        return 8
    return None


def header_stamp_ns(data: bytes | memoryview, offset: int = 4) -> int | None:
    """Stamp of a Header-first (or Time-first) CDR message without deserializing it; with
    ``offset`` 8, of the first element of a leading sequence of such messages.

    Layout: 4 bytes encapsulation header (byte 1: 0x01 little endian, 0x00 big endian), then
    int32 sec and uint32 nanosec at CDR offset 0 (4-aligned, so no padding); for a sequence its
    uint32 length first (0: no stamp). Returns None for a zero or invalid stamp, so the caller
    falls back to the receive time.
    """
    if len(data) < offset + 8:
        return None
    little = bool(data[1] & 1)
    fmt = _TIME_LE if little else _TIME_BE
    if offset == 8 and struct.unpack_from('<I' if little else '>I', data, 4)[0] == 0:
        return None
    sec, nsec = fmt.unpack_from(data, offset)
    if sec < 0 or nsec >= 1_000_000_000 or (sec == 0 and nsec == 0):
        return None
    return sec * 1_000_000_000 + nsec


def log_time_ns(data: bytes | memoryview, has_stamp: bool | int | None,
                receive_time_ns: int) -> int:
    """The log-time rule: the stamp where the type has one (``has_stamp``: True or the offset
    :func:`stamp_offset` gives) and it is set, else the receive time."""
    if has_stamp:
        stamp = header_stamp_ns(data, 4 if has_stamp is True else has_stamp)
        if stamp is not None:
            return stamp
    return receive_time_ns


def make_qos(
    *,
    history: str = 'keep_last',
    depth: int = 10,
    reliability: str = 'reliable',
    durability: str = 'volatile',
    deadline_ns: int | None = None,
    lifespan_ns: int | None = None,
    liveliness: str = 'automatic',
    liveliness_lease_duration_ns: int | None = None,
    avoid_ros_namespace_conventions: bool = False,
) -> Qos:
    """A rosbags Qos from plain values; durations None = infinite (as rosbag2 writes them)."""

    def time_of(ns: int | None) -> QosTime:
        ns = 2**63 - 1 if ns is None else int(ns)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(
        QosHistory[history.upper()],
        int(depth),
        QosReliability[reliability.upper()],
        QosDurability[durability.upper()],
        time_of(deadline_ns),
        time_of(lifespan_ns),
        QosLiveliness[liveliness.upper()],
        time_of(liveliness_lease_duration_ns),
        bool(avoid_ros_namespace_conventions),
    )


def _set_distro(yaml_text: str, top_key: str | None) -> str:
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    data = yaml.load(yaml_text)
    (data[top_key] if top_key else data)['ros_distro'] = ROS_DISTRO
    out = StringIO()
    yaml.dump(data, out)
    return out.getvalue()


class BagWriter:
    """Write one rosbag2 v9 MCAP bag directory.

    Usage::

        with BagWriter(path) as bag:
            bag.add_topic('cmd_vel', 'geometry_msgs/msg/TwistStamped', qos=[make_qos()])
            bag.write('cmd_vel', t_ns, cdr_bytes)
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        typestore: Typestore | None = None,
        compress: bool = True,
        flush_interval_s: float | None = DEFAULT_FLUSH_INTERVAL_S,
        custom_data: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.typestore = typestore if typestore is not None else build_typestore()
        self.flush_interval_s = flush_interval_s
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            # STORAGE = the storage plugin compresses: zstd MCAP chunks, as rosbag2's
            # `zstd_fast`/`zstd_small` presets do; metadata then says no file/message compression.
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, str(value))
        self._connections: dict[str, Connection] = {}
        self._has_stamp: dict[str, int | None] = {}  # topic -> stamp offset
        self.counts: dict[str, int] = {}
        self.total = 0  # messages written, all topics
        self._open = False
        self._last_flush = time.monotonic()
        self._chunks_flushed = 0

    # -- lifecycle ---------------------------------------------------------------------------
    def open(self) -> BagWriter:
        self._writer.open()
        storage = self._writer.storage
        original_close = storage.close

        def close_with_distro(version: int, metadata: str) -> None:
            original_close(version, _set_distro(metadata, None).strip())

        storage.close = close_with_distro
        self._open = True
        return self

    def close(self) -> None:
        if not self._open:
            return
        self._open = False
        self._writer.close()
        meta = self.path / 'metadata.yaml'
        meta.write_text(
            _set_distro(meta.read_text(encoding='utf8'), 'rosbag2_bagfile_information'),
            encoding='utf8',
        )

    def abort(self) -> None:
        """Stop without writing summary or metadata.yaml (the bag then needs `repair`)."""
        self._open = False
        self._writer.abort()

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    # -- topics and messages -----------------------------------------------------------------
    @property
    def topics(self) -> dict[str, str]:
        return {topic: conn.msgtype for topic, conn in self._connections.items()}

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        *,
        qos: Sequence[Qos] = (),
        msgdef: str | None = None,
        rihs01: str | None = None,
    ) -> Connection:
        """Register a topic (once). `msgtype` as 'pkg/msg/Name' or 'pkg/Name'.

        Without msgdef/rihs01 the definition comes from the type store; an unknown type is an
        error here rather than a bag that nobody can decode.
        """
        if not self._open:
            raise RuntimeError('BagWriter is not open')
        msgtype = normalize_type(msgtype)
        if topic in self._connections:
            existing = self._connections[topic]
            if existing.msgtype != msgtype:
                raise ValueError(
                    f'{topic}: type {msgtype} differs from recorded {existing.msgtype}')
            return existing
        if msgdef is None:
            if msgtype not in self.typestore.fielddefs:
                raise KeyError(f'{topic}: message type {msgtype} is not in the type store')
            conn = self._writer.add_connection(
                topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(qos)
            )
            self._has_stamp[topic] = stamp_offset(self.typestore, msgtype)
        else:
            conn = self._writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=rihs01 or '', offered_qos_profiles=list(qos)
            )
            known = msgtype in self.typestore.fielddefs
            self._has_stamp[topic] = stamp_offset(self.typestore, msgtype) if known else None
        self._connections[topic] = conn
        self.counts[topic] = 0
        return conn

    def has_stamp(self, topic: str) -> bool:
        return self._has_stamp[topic] is not None

    def stamp_offset(self, topic: str) -> int | None:
        """Where the topic's log time is read from (:func:`stamp_offset`; None: receive time)."""
        return self._has_stamp[topic]

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message with its log time."""
        conn = self._connections[topic]
        self._writer.write(conn, int(timestamp_ns), data)
        self.counts[topic] += 1
        self.total += 1
        self._maybe_flush()

    def write_received(self, topic: str, receive_time_ns: int, data: bytes | memoryview) -> int:
        """Write with the log-time rule; returns the log time used."""
        stamp = log_time_ns(data, self._has_stamp[topic], receive_time_ns)
        self.write(topic, stamp, data)
        return stamp

    def flush(self) -> None:
        """Close the pending chunk and push it to disk (readable after a SIGKILL)."""
        storage = self._writer.storage
        if storage is None:
            return
        if storage.chunk.bio.tell():
            storage.close_chunk()
        self._flush_file()

    def _flush_file(self) -> None:
        storage = self._writer.storage
        storage.bio.flush()
        self._chunks_flushed = len(storage.chunks)
        self._last_flush = time.monotonic()

    def _maybe_flush(self) -> None:
        storage = self._writer.storage
        if len(storage.chunks) != self._chunks_flushed:
            self._flush_file()  # rosbags closed a full (1 MiB) chunk: make it durable
        elif (
            self.flush_interval_s is not None
            and time.monotonic() - self._last_flush >= self.flush_interval_s
        ):
            self.flush()

    def maybe_flush(self) -> None:
        """Time-based flush for idle periods (call from a timer)."""
        if self._open:
            self._maybe_flush()


def normalize_type(msgtype: str) -> str:
    """'pkg/Name' or 'pkg/msg/Name' -> 'pkg/msg/Name'."""
    parts = msgtype.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3 and all(parts):
        return msgtype
    raise ValueError(f'not a message type name: {msgtype!r}')


def write_messages(
    path: str | os.PathLike[str],
    messages: Iterable[tuple[str, str, int, object]],
    *,
    typestore: Typestore | None = None,
    qos: dict[str, Sequence[Qos]] | None = None,
    **kwargs,
) -> Path:
    """Write (topic, msgtype, log_time_ns, message object) tuples, serializing with rosbags.

    For tests, synthetic bags and exports from offline tools; the recorder writes raw bytes.
    """
    store = typestore if typestore is not None else build_typestore()
    with BagWriter(path, typestore=store, **kwargs) as bag:
        for topic, msgtype, stamp, msg in messages:
            msgtype = normalize_type(msgtype)
            bag.add_topic(topic, msgtype, qos=(qos or {}).get(topic, (make_qos(),)))
            bag.write(topic, stamp, store.serialize_cdr(msg, msgtype))
    return Path(path)
