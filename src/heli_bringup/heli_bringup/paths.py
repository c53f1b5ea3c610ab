"""Where the config files are, and where runs go.

``config/`` lives at the top of the checkout and is installed with heli_bringup as
``share/heli_bringup/config/``.  :func:`config_dir` finds it: ``HELI_CONFIG_DIR`` if set, the
checkout's when this package runs from it (an editable install), otherwise the installed copy —
through the ament index when a workspace is sourced, else under this package's install prefix
(a pip or colcon install puts ``share/`` beside ``lib/``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

__all__ = ["config_dir", "runs_dir", "new_run_dir", "ConfigNotFound"]

PACKAGE = "heli_bringup"
_HERE = Path(__file__).resolve()


class ConfigNotFound(FileNotFoundError):
    """No config directory: neither a checkout nor an install of heli_bringup."""


def _candidates():
    env = os.environ.get("HELI_CONFIG_DIR")
    if env:
        yield Path(env)
        return
    checkout = _HERE.parents[3]  # <checkout>/src/heli_bringup/heli_bringup/paths.py
    if (checkout / "src" / PACKAGE / "package.xml").is_file():
        yield checkout / "config"
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            yield Path(get_package_share_directory(PACKAGE)) / "config"
        except (PackageNotFoundError, LookupError, ValueError, OSError):  # not indexed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:
        pass
    for parent in _HERE.parents:  # <prefix>/lib/pythonX.Y/site-packages/heli_bringup/paths.py
        if parent.name in ("site-packages", "dist-packages"):
            yield parent.parents[2] / "share" / PACKAGE / "config"
            break


def config_dir() -> Path:
    """The directory of the ROS params files (``sim.yaml``, ``controller.yaml``, ...)."""
    tried = []
    for c in _candidates():
        if (c / "controller.yaml").is_file():
            return c
        tried.append(str(c))
    raise ConfigNotFound("no heli config directory found (looked in: " + (", ".join(tried) or "nowhere")
                         + "); set HELI_CONFIG_DIR or install heli_bringup")


def runs_dir() -> Path:
    """Where runs go unless ``--out`` / ``--record`` says otherwise: ``./runs`` of the current directory."""
    return Path.cwd() / "runs"


def new_run_dir(prefix: str = "") -> Path:
    """A new timestamped directory name under :func:`runs_dir` (not created)."""
    return runs_dir() / time.strftime(f"{prefix}%Y%m%d-%H%M%S")
