"""rosbags type store for aicon_ros bags: ROS 2 Jazzy types plus our aicon_msgs.

The custom types are registered from the `.msg` text, so bags written with this store embed
complete `ros2msg` schemas and any reader (rosbags, mcap-ros2, Foxglove) decodes them without
aicon_msgs installed. Pure Python, no rclpy.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MSG_PACKAGE = 'aicon_msgs'
_SOURCE_MSG_DIR = Path(__file__).resolve().parents[2] / 'msg_defs' / 'msg'


def find_msg_dir(explicit: str | os.PathLike[str] | None = None) -> Path:
    """Directory holding the aicon_msgs `.msg` files.

    Order: an explicit directory, the installed package share (ament index: `aicon_msgs`, then
    `aicon_ros`), then the source tree `msg_defs/msg`. Installed files win over the source tree
    so that a bag carries the definitions the running graph was actually built from.
    """
    if explicit is not None:
        path = Path(explicit)
        if not any(path.glob('*.msg')):
            raise FileNotFoundError(f'no .msg files in {path}')
        return path
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:  # plain Python without ROS: the source tree is all there is
        pass
    else:
        for package in (MSG_PACKAGE, 'aicon_ros'):
            try:
                share = Path(get_package_share_directory(package)) / 'msg'
            except (PackageNotFoundError, KeyError, ValueError):
                continue
            if any(share.glob('*.msg')):
                return share
    if any(_SOURCE_MSG_DIR.glob('*.msg')):
        return _SOURCE_MSG_DIR
    raise FileNotFoundError(
        f'no {MSG_PACKAGE} .msg files found (ament index or {_SOURCE_MSG_DIR})'
    )


def custom_types(msg_dir: str | os.PathLike[str] | None = None) -> dict:
    """rosbags type dict of every `<msg_dir>/*.msg` as `aicon_msgs/msg/<Name>`."""
    directory = find_msg_dir(msg_dir)
    types: dict = {}
    for path in sorted(directory.glob('*.msg')):
        name = f'{MSG_PACKAGE}/msg/{path.stem}'
        types.update(get_types_from_msg(path.read_text(encoding='utf8'), name))
    return types


@functools.lru_cache(maxsize=4)
def _cached(msg_dir: str | None) -> Typestore:
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(custom_types(msg_dir))
    return store


def build_typestore(msg_dir: str | os.PathLike[str] | None = None) -> Typestore:
    """Jazzy type store with the aicon_msgs types registered (cached per directory)."""
    return _cached(None if msg_dir is None else str(msg_dir))


def plain_typestore() -> Typestore:
    """Jazzy type store without our types: what a reader without aicon_msgs has."""
    return get_typestore(Stores.ROS2_JAZZY)
