"""One resolver for configuration files: models, scenarios and node parameter files.

    find_config("models", "base")          # -> .../config/models/base.yaml
    find_config("scenarios", "e4_fov")     # -> .../config/scenarios/e4_fov.yaml
    find_config("params", "aicon_node")    # -> .../config/aicon_node.yaml
    config_names("models")                 # every name that resolves

Search order (first hit wins):

1. an explicit path: a name with a directory part, or an existing file, is taken as given
   (it must exist);
2. the directories listed in ``$AICON_MODEL_PATH``, ``$AICON_SCENARIO_PATH`` or
   ``$AICON_PARAMS_PATH`` (``os.pathsep``-separated);
3. ``config/`` of the source tree, when running from a checkout;
4. the installed share directory ``share/aicon_ros/config/`` (found through the ament index,
   else under ``sys.prefix``).

A bare name may carry its ``.yaml`` suffix or not. Not found: :class:`FileNotFoundError` that
names every directory searched. Plain Python (no ROS needed: the ament index is optional).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# kind -> (environment variable, sub-directory of config/, what one file is)
KINDS = {
    "models": ("AICON_MODEL_PATH", "models", "model"),
    "scenarios": ("AICON_SCENARIO_PATH", "scenarios", "scenario"),
    "params": ("AICON_PARAMS_PATH", "", "parameter file"),
    "scenes": ("AICON_SCENE_PATH", "mujoco", "MuJoCo scene"),  # MJCF: NAME.xml (aicon_ros.mujoco)
}
_SUFFIXES = (".yaml", ".yml")
_SOURCE_CONFIG = Path(__file__).resolve().parents[1] / "config"


def _share_config() -> list[Path]:
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory("aicon_ros")) / "config")
    except Exception:  # noqa: BLE001 - no ament index or package not registered there
        pass
    dirs.append(Path(sys.prefix) / "share" / "aicon_ros" / "config")
    return dirs


def config_dirs(kind: str) -> list[Path]:
    """The existing directories searched for ``kind``, in search order (no duplicates)."""
    if kind not in KINDS:
        raise ValueError(f"unknown config kind {kind!r}; known {sorted(KINDS)}")
    env, sub, _ = KINDS[kind]
    dirs = [Path(p) for p in os.environ.get(env, "").split(os.pathsep) if p]
    dirs += [d / sub for d in (_SOURCE_CONFIG, *_share_config())]
    out = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in {o.resolve() for o in out}:
            out.append(d)
    return out


def find_config(kind: str, name: str | os.PathLike[str]) -> Path:
    """The file of ``name`` (a name or a path) of ``kind``; see the module docstring."""
    what = KINDS[kind][2] if kind in KINDS else kind
    p = Path(name)
    if p.is_file():
        return p
    if len(p.parts) > 1:
        raise FileNotFoundError(f"{what} file {name} not found")
    file_name = p.name if p.suffix in _SUFFIXES else p.name + ".yaml"
    dirs = config_dirs(kind)
    for d in dirs:
        if (d / file_name).is_file():
            return d / file_name
    raise FileNotFoundError(f"no {what} {str(name)!r} (looked in {[str(d) for d in dirs]})")


def load_config(kind: str, name, loader):
    """``loader(name)`` with errors as :class:`aicon_ros.errors.InputError` of the file ``name``
    resolves to (or of ``name`` itself when it resolves to none): one line naming the file."""
    from aicon_ros.errors import reading

    try:
        path = str(find_config(kind, name))
    except (FileNotFoundError, ValueError):
        path = str(name)
    with reading(path):
        return loader(name)


def config_names(kind: str) -> list[str]:
    """Every bare name of ``kind`` that :func:`find_config` resolves."""
    return sorted({f.stem for d in config_dirs(kind) for f in d.iterdir()
                   if f.suffix in _SUFFIXES and f.is_file()})
