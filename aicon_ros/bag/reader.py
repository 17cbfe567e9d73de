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


def mcap_files(path: str | os.PathLike[str]) -> list[Path]:
    """The bag's MCAP files in order (by metadata where present, else sorted by name)."""
    directory = bag_dir(path)
    meta = directory / 'metadata.yaml'
    if meta.exists():
        from ruamel.yaml import YAML

        info = YAML(typ='safe').load(meta.read_text(encoding='utf8'))
        files = info['rosbag2_bagfile_information'].get('relative_file_paths') or []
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
    """An AnyReader (not yet opened) over one rosbag2 directory, decoding by the bag's schemas."""
    return AnyReader([bag_dir(path)], default_typestore=plain_typestore())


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
