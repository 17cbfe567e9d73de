"""Reading bags: decoded messages via rosbags' AnyReader, raw MCAP records via `mcap`.

Decoding uses the schemas embedded in the bag (a Jazzy type store without aicon_msgs), so the
analysis tools work on machines where our messages are not installed. Pure Python, no rclpy.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Iterable, Iterator

from rosbags.highlevel import AnyReader

from .typestore import plain_typestore


def bag_dir(path: str | os.PathLike[str]) -> Path:
    """The rosbag2 directory for a directory, its metadata.yaml or one of its .mcap files."""
    path = Path(path)
    if path.is_file():
        path = path.parent
    if not path.is_dir():
        raise FileNotFoundError(f'no bag at {path}')
    return path


MCAP_MAGIC = b'\x89MCAP0\r\n'
# What rosbags needs of metadata.yaml's rosbag2_bagfile_information to open a bag.
METADATA_KEYS = ('version', 'storage_identifier', 'relative_file_paths', 'duration',
                 'starting_time', 'message_count', 'topics_with_message_count')


def read_metadata(path: str | os.PathLike[str]) -> dict:
    """metadata.yaml's ``rosbag2_bagfile_information`` (InputError naming the file: not YAML,
    not a rosbag2 metadata file)."""
    from ruamel.yaml import YAML

    from aicon_ros.errors import InputError, reading

    meta = bag_dir(path) / 'metadata.yaml'
    with reading(meta):
        doc = YAML(typ='safe').load(meta.read_text(encoding='utf8'))
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise InputError(meta, 'no rosbag2_bagfile_information mapping: not a rosbag2 '
                         'metadata file')
    return info


def check_mcap(path: Path) -> str | None:
    """What is wrong with one MCAP file (None: it starts and ends with the MCAP magic)."""
    try:
        size = path.stat().st_size
        with open(path, 'rb') as fh:
            head = fh.read(len(MCAP_MAGIC))
            fh.seek(max(0, size - len(MCAP_MAGIC)))
            tail = fh.read(len(MCAP_MAGIC))
    except OSError as exc:
        return f'cannot read: {exc.strerror}'
    if head != MCAP_MAGIC:
        return 'not an MCAP file'
    if size < 2 * len(MCAP_MAGIC) or tail != MCAP_MAGIC:
        return 'truncated: no MCAP footer (aicon-bag repair rebuilds the bag)'
    return None


def check_bag(path: str | os.PathLike[str]) -> Path:
    """The bag directory of ``path`` when it can be read whole; else InputError naming the
    file and what is wrong: no bag, metadata.yaml missing, malformed or lacking a key, an MCAP
    file missing, not MCAP or truncated."""
    from aicon_ros.errors import InputError

    directory = bag_dir(path)
    meta = directory / 'metadata.yaml'
    if not meta.exists():
        raise InputError(directory, 'no metadata.yaml (a recorder killed before closing the '
                         'bag? aicon-bag repair rebuilds it)')
    info = read_metadata(directory)
    missing = [k for k in METADATA_KEYS if k not in info]
    if missing:
        raise InputError(meta, f"missing key {missing[0]!r} in rosbag2_bagfile_information")
    files = [directory / name for name in info['relative_file_paths'] or []]
    if not files:
        raise InputError(meta, 'relative_file_paths lists no file')
    for f in files:
        if not f.exists():
            raise InputError(f, 'listed in metadata.yaml but missing')
        problem = check_mcap(f)
        if problem:
            raise InputError(f, problem)
    return directory


def mcap_files(path: str | os.PathLike[str]) -> list[Path]:
    """The bag's MCAP files in order (by metadata where present, else sorted by name)."""
    directory = bag_dir(path)
    meta = directory / 'metadata.yaml'
    if meta.exists():
        info = read_metadata(directory)
        files = info.get('relative_file_paths') or []
        paths = [directory / name for name in files]
        if paths and all(p.exists() for p in paths):
            return paths
    return sorted(p for p in directory.glob('*.mcap'))


def select_topics(available: Iterable[str], names=(), regex: str | None = None) -> list[str]:
    """Topics matching any exact name (with or without the leading '/') or the regex.

    No names and no regex selects all.
    """
    available = list(available)
    if not names and not regex:
        return available
    wanted = {n.lstrip('/') for n in names}
    pattern = re.compile(regex) if regex else None
    return [
        t for t in available
        if t.lstrip('/') in wanted or (pattern is not None and pattern.search(t))
    ]


def open_reader(path: str | os.PathLike[str]) -> AnyReader:
    """An AnyReader (not yet opened) over one rosbag2 directory, decoding by the bag's schemas;
    the bag is checked first (:func:`check_bag`)."""
    return AnyReader([check_bag(path)], default_typestore=plain_typestore())


def iter_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None
) -> Iterator[tuple[str, str, int, object]]:
    """Yield (topic, msgtype, log_time_ns, decoded message) in log-time order."""
    with open_reader(path) as reader:
        conns = reader.connections
        if topics is not None:
            wanted = {t.lstrip('/') for t in topics}
            conns = [c for c in conns if c.topic.lstrip('/') in wanted]
            if not conns:  # rosbags reads *all* connections for an empty list
                return
        for conn, stamp, raw in reader.messages(connections=conns):
            yield conn.topic, conn.msgtype, stamp, reader.deserialize(raw, conn.msgtype)


def read_topics(
    path: str | os.PathLike[str], topics: Iterable[str]
) -> dict[str, list[tuple[int, object]]]:
    """{name as given: [(log_time_ns, message), ...]}; names match with or without leading '/'."""
    topics = list(topics)
    out: dict[str, list[tuple[int, object]]] = {t: [] for t in topics}
    by_bare = {t.lstrip('/'): out[t] for t in topics}
    for topic, _, stamp, msg in iter_messages(path, topics):
        by_bare[topic.lstrip('/')].append((stamp, msg))
    return out
