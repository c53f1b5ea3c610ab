"""The graph orchestrator (`ros2 launch` is not available): plan the processes, then run them in phases.

Each node of the graph (``graphs.py``) runs as its own process (or all in one with --composed), with
its YAML from the config directory (``paths.config_dir``) and the command line's overrides, checked
first (``overrides.py``).  :mod:`.plan` says what runs, with which argv and what waits for what, without
starting anything; :mod:`.run` starts, watches and stops: it refuses a domain another graph is using,
waits until the graph is discovered, shows a status line from /diagnostics, warns of foreign publishers
on the loop, and stops the nodes in order — plant first, so its input goes to 0 before the controller
disappears — on the end of the run, Ctrl-C or SIGTERM.  A node that dies stops the others; its code is
translated into the command's (heli_nodekit.exit_codes).  No process is left behind (children also get
PR_SET_PDEATHSIG).
"""

from .options import Refused, RunOptions, network_line, ros_environment, split
from .plan import plan
from .run import check_recording, run_graph

__all__ = ["RunOptions", "Refused", "plan", "run_graph", "check_recording", "network_line", "ros_environment",
           "split"]
