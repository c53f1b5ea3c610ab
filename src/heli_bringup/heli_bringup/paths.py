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

from heli_nodekit.share import share_candidates

__all__ = ["config_dir", "runs_dir", "new_run_dir", "ConfigNotFound"]

PACKAGE = "heli_bringup"


class ConfigNotFound(FileNotFoundError):
    """No config directory: neither a checkout nor an install of heli_bringup."""


def _candidates():
    env = os.environ.get("HELI_CONFIG_DIR")
    if env:
        yield Path(env)
        return
    yield from share_candidates(PACKAGE, __file__, "config", "config")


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
