"""`aicon-bag info`: what `ros2 bag info` prints (duration, counts, types, QoS, storage).

Reads metadata.yaml when present; for a bag without it (recorder killed) it reads the MCAP
summary, or scans the records, and says that the bag needs `aicon-bag repair`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2.metadata import parse_qos

from .reader import bag_dir, check_mcap, mcap_files, read_metadata


@dataclass
class TopicInfo:
    name: str
    msgtype: str
    count: int
    qos: list = field(default_factory=list)  # rosbags Qos tuples
    serialization_format: str = 'cdr'


@dataclass
class BagInfo:
    path: Path
    files: list[Path]
    size_bytes: int
    storage: str
    version: int | None
    ros_distro: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicInfo]
    compression: str
    source: str  # 'metadata.yaml', 'mcap summary' or 'mcap scan'
    custom_data: dict = field(default_factory=dict)
    # (file, what is wrong): MCAP files missing, not MCAP or truncated (reader.check_mcap)
    problems: list = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9

    def text(self) -> str:
        def qos_text(q) -> str:
            return (f'{q.reliability.name.lower()}/{q.durability.name.lower()}/'
                    f'{q.history.name.lower()}({q.depth})')

        width = max([len(t.name) for t in self.topics] + [5])
        lines = [
            f'Files:             {", ".join(f.name for f in self.files)}',
            f'Bag size:          {_human(self.size_bytes)}',
            f'Storage id:        {self.storage}'
            + (f' (chunks: {self.compression})' if self.compression else ''),
            f'ROS Distro:        {self.ros_distro}',
            f'Version:           {self.version}',
            f'Duration:          {self.duration_s:.3f}s',
            f'Start:             {_stamp(self.start_ns)}',
            f'End:               {_stamp(self.end_ns)}',
            f'Messages:          {self.message_count}',
            f'Info from:         {self.source}',
            'Topic information:',
        ]
        for t in sorted(self.topics, key=lambda x: x.name):
            qos = ', '.join(qos_text(q) for q in t.qos) or '-'
            lines.append(f'  {t.name:<{width}}  {t.msgtype:<40} {t.count:>8} msgs  qos: {qos}')
        if self.source != 'metadata.yaml':
            lines.append('metadata.yaml missing: run `aicon-bag repair` to rebuild it')
        return '\n'.join(lines)


def _human(n: float) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{int(n)} B'
        n /= 1024
    return str(n)


def _stamp(ns: int) -> str:
    return f'{ns / 1e9:.9f} s ({ns} ns)'


def _chunk_compression(files: list[Path]) -> str:
    kinds = set()
    for f in files:
        try:
            with open(f, 'rb') as fh:
                summary = make_reader(fh).get_summary()
        except Exception:
            continue
        if summary is not None:
            kinds |= {c.compression or 'none' for c in summary.chunk_indexes}
    return ','.join(sorted(kinds))


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """What ``aicon-bag info`` prints; InputError (one line naming the file) for a
    metadata.yaml that is not YAML or lacks a key; damaged MCAP files are listed in
    ``problems``."""
    from aicon_ros.errors import reading

    directory = bag_dir(path)
    files = mcap_files(directory)
    meta_path = directory / 'metadata.yaml'
    if meta_path.exists():
        info = read_metadata(directory)
        listed = [directory / n for n in info.get('relative_file_paths') or []]
        problems = [(f, 'listed in metadata.yaml but missing') for f in listed
                    if not f.exists()]
        files = [f for f in files if f.exists()]
        problems += [(f, why) for f in files for why in [check_mcap(f)] if why]
        size = sum(f.stat().st_size for f in files)
        with reading(meta_path):
            start = info['starting_time']['nanoseconds_since_epoch']
            topics = [
                TopicInfo(
                    t['topic_metadata']['name'],
                    t['topic_metadata']['type'],
                    t['message_count'],
                    parse_qos(t['topic_metadata'].get('offered_qos_profiles') or []),
                    t['topic_metadata'].get('serialization_format', 'cdr'),
                )
                for t in info['topics_with_message_count']
            ]
            return BagInfo(
                directory, files, size, info.get('storage_identifier', ''), info.get('version'),
                info.get('ros_distro', ''), start, start + info['duration']['nanoseconds'],
                info['message_count'], topics, _chunk_compression(files), 'metadata.yaml',
                info.get('custom_data') or {}, problems,
            )
    size = sum(f.stat().st_size for f in files)
    out = _info_from_mcap(directory, files, size)
    out.problems = [(f, why) for f in files for why in [check_mcap(f)] if why]
    if not files:
        out.problems.append((directory, 'no metadata.yaml and no MCAP file: not a bag'))
    return out


def _info_from_mcap(directory: Path, files: list[Path], size: int) -> BagInfo:
    topics: dict[str, TopicInfo] = {}
    start, end, source = 2**63 - 1, 0, 'mcap summary'
    for f in files:
        with open(f, 'rb') as fh:
            try:
                summary = make_reader(fh).get_summary()
            except Exception:  # noqa: BLE001 - no footer/summary, or not even a header yet
                summary = None
            if summary is not None and summary.statistics is not None:
                stats = summary.statistics
                for cid, ch in summary.channels.items():
                    schema = summary.schemas.get(ch.schema_id)
                    t = topics.setdefault(ch.topic, _topic(ch, schema))
                    t.count += stats.channel_message_counts.get(cid, 0)
                if stats.message_count:
                    start = min(start, stats.message_start_time)
                    end = max(end, stats.message_end_time)
                continue
        source = 'mcap scan'
        start, end = _scan(f, topics, start, end)
    total = sum(t.count for t in topics.values())
    if total == 0:
        start = end = 0
    return BagInfo(directory, files, size, 'mcap', None, '', start, end, total,
                   list(topics.values()), _chunk_compression(files), source)


def _topic(channel, schema) -> TopicInfo:
    qos = parse_qos(channel.metadata.get('offered_qos_profiles', ''))
    return TopicInfo(channel.topic, schema.name if schema else '?', 0, qos,
                     channel.message_encoding)


def _scan(path: Path, topics: dict[str, TopicInfo], start: int, end: int) -> tuple[int, int]:
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas, by_id = {}, {}
    with open(path, 'rb') as fh:
        try:
            for record in StreamReader(fh).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    by_id[record.id] = topics.setdefault(
                        record.topic, _topic(record, schemas.get(record.schema_id)))
                elif isinstance(record, Message) and record.channel_id in by_id:
                    by_id[record.channel_id].count += 1
                    start, end = min(start, record.log_time), max(end, record.log_time)
        except Exception:  # noqa: BLE001 - truncated file: count what is complete
            pass
    return start, end
