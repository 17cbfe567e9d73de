"""AICON against a MuJoCo world: scenes, physics, a rendered camera (``aicon-mujoco``).

* :mod:`.scene`: a scenario file (config/scenarios/) -> a MuJoCo scene (config/mujoco/*.xml +
  the target, obstacles and camera of the scenario); what does not map is refused.
* :mod:`.world`: the scene stepped at its physics rate, one control period per command;
  odometry with noise, ground truth, the camera image. Free of ROS.
* :mod:`.episodes`: closed-loop episodes without ROS through the same rules as the graph
  (world, detector, aicon-vision's front end, aicon_node's intake and runtime);
  ``aicon-mujoco-batch``.
* :mod:`.node`: the ROS node ``aicon-mujoco`` (thin: arrays <-> messages).

MuJoCo is optional for the rest of the project: :func:`import_mujoco` imports it with
``MUJOCO_GL=egl`` (the default set here; offscreen rendering through EGL, e.g. Mesa's software
driver) and raises :class:`MujocoUnavailable` with what is missing.
"""

from __future__ import annotations

import os

MUJOCO_PIN = "mujoco==4.2.0"


class MujocoUnavailable(RuntimeError):
    """MuJoCo or its offscreen rendering is missing; the message names what."""


def import_mujoco():
    """The ``mujoco`` module (``MUJOCO_GL`` defaults to ``egl``); :class:`MujocoUnavailable`
    when it is not installed."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except ImportError as exc:
        raise MujocoUnavailable(
            f"MuJoCo is not installed ({exc}): `make setup` installs {MUJOCO_PIN} "
            f"(or: pip install {MUJOCO_PIN})") from None
    return mujoco


def renderer(model, width: int, height: int):
    """A ``mujoco.Renderer`` of ``width`` x ``height``; :class:`MujocoUnavailable` naming what
    is missing when offscreen rendering does not start."""
    mujoco = import_mujoco()
    gl = os.environ.get("MUJOCO_GL", "")
    try:
        return mujoco.Renderer(model, height=int(height), width=int(width))
    except Exception as exc:  # noqa: BLE001 - EGL/OpenGL failures come in many types
        hint = ("EGL: libEGL.so.1 and a Mesa EGL driver (Debian: apt-get install libegl1 "
                "libegl-mesa0 libgl1-mesa-dri)" if gl == "egl" else
                f"the OpenGL back end MUJOCO_GL={gl!r}; MUJOCO_GL=egl is the tested one")
        raise MujocoUnavailable(
            f"MuJoCo offscreen rendering (MUJOCO_GL={gl}) failed: {type(exc).__name__}: "
            f"{exc}. The camera needs {hint}") from None


def rendering_problem() -> str | None:
    """None when MuJoCo renders offscreen here, else why not (tests skip with it)."""
    try:
        mujoco = import_mujoco()
        r = renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8)
        r.close()
    except MujocoUnavailable as exc:
        return str(exc)
    return None
