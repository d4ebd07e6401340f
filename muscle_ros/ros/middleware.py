"""The Fast DDS profile the node uses by default (``config/fastdds_profile.xml``).

Fast DDS reads its XML profile from the file named by ``FASTRTPS_DEFAULT_PROFILES_FILE``
(Fast DDS 2.x, ROS 2 Jazzy) or ``FASTDDS_DEFAULT_PROFILES_FILE`` (Fast DDS 3.x) when
the first participant of the process is created, that is at the first node, after
``rclpy.init``. :func:`use_bundled_profile` points both at the bundled profile, so a
``muscle_node`` started by hand gets shared memory large enough for a marker set and
fast repair of lost fragments without anyone setting a variable.

The user's choice wins:

* either variable already set (to anything): nothing is changed;
* ``MUSCLE_ROS_DDS_PROFILE=off`` (or ``0``, ``false``, ``no``, ``none``): nothing is
  changed, Fast DDS runs on its defaults;
* ``MUSCLE_ROS_DDS_PROFILE=/path/to/profile.xml``: that file instead of ours;
* another ``RMW_IMPLEMENTATION`` than Fast DDS: nothing is changed.

Only this process is affected (and the children it starts afterwards, which inherit
the environment). Other processes, RViz among them, need the variable themselves:
:func:`bundled_profile_path` says where the file is.
"""
from __future__ import annotations

import os

__all__ = ["PROFILE_ENV", "PROFILE_NAME", "FASTDDS_ENV_VARS", "bundled_profile_path",
           "use_bundled_profile"]

PROFILE_NAME = "fastdds_profile.xml"
PROFILE_ENV = "MUSCLE_ROS_DDS_PROFILE"
FASTDDS_ENV_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
_OFF = ("off", "0", "false", "no", "none")


def bundled_profile_path() -> str | None:
    """Path of the shipped profile (source tree, colcon install space or pip prefix:
    the places :func:`muscle_ros.io.bundled.scene_candidates` lists), else None."""
    from ..io.bundled import scene_candidates
    for c in scene_candidates(PROFILE_NAME):
        if os.path.isfile(c):
            return os.path.normpath(c)
    return None


def use_bundled_profile(environ=None) -> str | None:
    """Before ``rclpy.init``: make Fast DDS load the bundled profile, unless the user
    chose otherwise (see the module's text). Returns the profile file now in effect
    for Fast DDS (ours, or the user's), or None for Fast DDS's defaults."""
    env = os.environ if environ is None else environ
    for var in FASTDDS_ENV_VARS:
        if env.get(var):
            return env[var]                              # the user's own profile
    rmw = env.get("RMW_IMPLEMENTATION", "")
    if rmw and not rmw.startswith("rmw_fastrtps"):
        return None                                      # not Fast DDS: not ours to set
    choice = env.get(PROFILE_ENV, "").strip()
    if choice.lower() in _OFF:
        return None
    path = os.path.abspath(choice) if choice else bundled_profile_path()
    if not path or not os.path.isfile(path):
        return None
    for var in FASTDDS_ENV_VARS:
        env[var] = path
    return path
