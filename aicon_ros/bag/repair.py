"""Rebuild a bag whose recorder died (SIGKILL, power loss): no metadata.yaml, no MCAP summary.

The MCAP file is read front to back with mcap's non-seeking `StreamReader`, which needs no
summary or footer. Every record up to the first incomplete one is kept; chunks are all or
nothing (a chunk cut off by the kill is dropped), so the result holds every message of every
completed chunk. The messages are then written, still serialized, into a fresh bag with
`BagWriter` (schemas, QoS and metadata.yaml rebuilt). Pure Python, no rclpy.
"""

from __future__ import annotations

import os
import shutil
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import get_types_from_msg
from rosbags.typesys.store import Typestore

from .reader import bag_dir, check_mcap, mcap_files
from .writer import BagWriter


@dataclass
class RepairReport:
    source: Path
    output: Path
    messages: dict[str, int] = field(default_factory=dict)
    bytes_read: int = 0
    bytes_total: int = 0
    stopped_by: str = ''  # why reading stopped early ('' = clean end of file)

    @property
    def total(self) -> int:
        return sum(self.messages.values())

    def text(self) -> str:
        lines = [f'repaired {self.source} -> {self.output}: {self.total} messages']
        lines += [f'  {topic}: {count}' for topic, count in sorted(self.messages.items())]
        lost = self.bytes_total - self.bytes_read
        if self.stopped_by:
            lines.append(f'  stopped at byte {self.bytes_read} of {self.bytes_total} '
                         f'({lost} bytes dropped): {self.stopped_by}')
        return '\n'.join(lines)


def _rihs01(schema: Schema) -> str:
    """Type hash for a ros2msg schema, computed as rosbags does (bags carry no hash in MCAP)."""
    if schema.encoding != 'ros2msg':
        return ''
    try:
        store = Typestore()
        store.register(get_types_from_msg(schema.data.decode('utf8'), schema.name))
        return store.hash_rihs01(schema.name)
    except Exception:  # a definition rosbags cannot parse still gets copied, without hash
        return ''


def needs_repair(path: str | os.PathLike[str]) -> bool:
    """True when metadata.yaml is missing or an MCAP file has no readable footer/summary."""
    directory = bag_dir(path)
    if not (directory / 'metadata.yaml').exists():
        return True
    from mcap.reader import make_reader

    for mcap in mcap_files(directory):
        try:
            with open(mcap, 'rb') as fh:
                if make_reader(fh).get_summary() is None:
                    return True
        except Exception:
            return True
    return False


def repair(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    *,
    keep_backup: bool = True,
    progress: bool = False,
) -> RepairReport:
    """Rebuild the bag at `path` into `output` (a new directory), or in place when None.

    In place: the rebuilt bag is written next to the original, then takes its name; the
    original directory is kept as `<path>.orig` unless `keep_backup` is False.
    """
    source = bag_dir(path)
    files = mcap_files(source)
    if not files:
        raise FileNotFoundError(f'no .mcap files in {source}')
    for f in files:  # a truncated file is what repair is for; one that never was MCAP is not
        if check_mcap(f) == 'not an MCAP file':
            from aicon_ros.errors import InputError

            raise InputError(f, 'not an MCAP file: nothing to repair')
    in_place = output is None
    target = (source.parent / f'.{source.name}.repair-{os.getpid()}') if in_place else Path(output)
    if target.exists():
        raise FileExistsError(f'{target} exists already')

    report = RepairReport(source=source, output=source if in_place else target)
    report.bytes_total = sum(f.stat().st_size for f in files)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=report.bytes_total, unit='B', unit_scale=True, desc='repair')

    writer = BagWriter(target, flush_interval_s=None, custom_data={'repaired_from': str(source)})
    writer.open()
    try:
        for mcap in files:
            _copy_file(mcap, writer, report, bar)
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    report.messages = dict(writer.counts)

    if in_place:
        backup = source.parent / f'{source.name}.orig'
        if backup.exists():
            backup = source.parent / f'{source.name}.orig-{int(time.time())}'
        source.rename(backup)
        target.rename(source)
        # rosbags names the MCAP after the directory it wrote: follow the rename.
        old = source / f'{target.name}.mcap'
        new = source / f'{source.name}.mcap'
        old.rename(new)
        meta = source / 'metadata.yaml'
        meta.write_text(
            meta.read_text(encoding='utf8').replace(old.name, new.name), encoding='utf8'
        )
        if not keep_backup:
            shutil.rmtree(backup)
    return report


def _copy_file(mcap: Path, writer: BagWriter, report: RepairReport, bar) -> None:
    schemas: dict[int, Schema] = {}
    topics: dict[int, str] = {}
    with open(mcap, 'rb') as fh:
        reader = StreamReader(fh, skip_magic=False)
        last = 0
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    topics[record.id] = _add_channel(writer, record, schemas)
                elif isinstance(record, Message):
                    topic = topics.get(record.channel_id)
                    if topic is not None:
                        writer.write(topic, record.log_time, record.data)
                pos = fh.tell()
                if bar is not None and pos != last:
                    bar.update(pos - last)
                last = pos
        except (McapError, EOFError, struct.error, ValueError, OSError) as exc:
            # zstd errors are ZstdError(Exception); a cut-off record shows up as one of these
            report.stopped_by = f'{type(exc).__name__}: {exc}'.strip(': ')
        except Exception as exc:  # noqa: BLE001 - decompressor errors have no common base
            report.stopped_by = f'{type(exc).__name__}: {exc}'
        report.bytes_read += last


def _add_channel(writer: BagWriter, channel: Channel, schemas: dict[int, Schema]) -> str:
    schema = schemas.get(channel.schema_id)
    if schema is None:
        raise ValueError(f'channel {channel.topic} refers to unknown schema {channel.schema_id}')
    qos = parse_qos(channel.metadata.get('offered_qos_profiles', ''))
    writer.add_topic(
        channel.topic,
        schema.name,
        qos=qos,
        msgdef=schema.data.decode('utf8'),
        rihs01=_rihs01(schema),
    )
    return channel.topic
