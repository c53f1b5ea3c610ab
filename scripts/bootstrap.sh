# Sourced by every user command: make sure the project venv (.venv) exists and matches the
# requirements, then leave $HELI_PY pointing at its python.
#   HELI_REQS: the requirements file this command needs (default requirements.txt)
set -euo pipefail
HELI_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
HELI_VENV="${HELI_VENV:-$HELI_ROOT/.venv}"  # overridable (the bootstrap tests use their own)
HELI_REQS="${HELI_REQS:-requirements.txt}"
PYTHON="${PYTHON:-python3}"

if ! command -v "$PYTHON" >/dev/null 2>&1; then
    echo "heli: no '$PYTHON' on PATH; install Python 3.10 or newer (or set PYTHON=...)" >&2
    exit 2
fi
# One look at the python (a start costs 0.1-0.2 s here; every command pays this): new enough, a sourced ROS 2
# Jazzy's rclpy (then the venv uses it through the system site packages instead of the wheels), Quanser's HIL
# SDK (python3-quanser-apis, never on PyPI: the venv sees it only through the system site packages).
HELI_PROBE="$("$PYTHON" -c '# heli probe
import os, sys
def has(m):
    try:
        __import__(m)
        return 1
    except Exception:
        return 0
ros = has("rclpy") if os.environ.get("ROS_DISTRO") == "jazzy" else 0
print(int(sys.version_info >= (3, 10)), ros, has("quanser.hardware"), "Python %d.%d.%d" % sys.version_info[:3])
' 2>/dev/null || true)"
read -r HELI_PY_NEW HELI_SYSTEM_ROS HELI_SYSTEM_SDK HELI_PY_VERSION <<< "${HELI_PROBE:-0 0 0 unknown}"
if [ "$HELI_PY_NEW" != 1 ]; then
    echo "heli: Python 3.10 or newer is needed, '$PYTHON' is $("$PYTHON" -V 2>&1)" >&2
    exit 2
fi
HELI_SYSTEM_SITE=0
if [ "$HELI_SYSTEM_ROS" = 1 ] || [ "$HELI_SYSTEM_SDK" = 1 ]; then
    HELI_SYSTEM_SITE=1
fi

# A venv made before ROS was sourced or the SDK installed cannot see them (--system-site-packages is chosen only
# when the venv is created): say so, and recreate it when asked (HELI_RECREATE=1).
if [ -x "$HELI_VENV/bin/python" ] && [ "$HELI_SYSTEM_SITE" = 1 ] \
        && ! grep -q '^include-system-site-packages *= *true' "$HELI_VENV/pyvenv.cfg" 2>/dev/null; then
    if [ "${HELI_RECREATE:-0}" = 1 ]; then
        echo "heli: recreating $HELI_VENV with the system site packages (HELI_RECREATE=1)" >&2
        rm -rf "$HELI_VENV"
    else
        what="the sourced ROS 2 Jazzy"
        [ "$HELI_SYSTEM_SDK" = 1 ] && what="Quanser's HIL SDK (quanser.hardware)"
        echo "heli: $HELI_VENV was made without the system site packages, so it cannot see $what;" \
             "recreate it: HELI_RECREATE=1 $0 ..." >&2
    fi
fi

_heli_stamp() {
    {
        echo "system_ros=$HELI_SYSTEM_ROS system_sdk=$HELI_SYSTEM_SDK python=$HELI_PY_VERSION"
        cat "$HELI_ROOT/requirements.txt" "$HELI_ROOT/$HELI_REQS"
        cat "$HELI_ROOT"/src/*/setup.py
    } | sha256sum | cut -d' ' -f1
}
HELI_STAMP_WANT="$(_heli_stamp)"
HELI_STAMP_FILE="$HELI_VENV/.heli-stamp-$(basename "$HELI_REQS" .txt)"

if [ ! -x "$HELI_VENV/bin/python" ] || [ "$(cat "$HELI_STAMP_FILE" 2>/dev/null)" != "$HELI_STAMP_WANT" ]; then
    echo "heli: setting up $HELI_VENV from $HELI_REQS (first run or requirements changed; takes a minute)..." >&2
    if [ ! -x "$HELI_VENV/bin/python" ]; then
        if [ "$HELI_SYSTEM_SITE" = 1 ]; then
            "$PYTHON" -m venv --system-site-packages "$HELI_VENV"
        else
            "$PYTHON" -m venv "$HELI_VENV"
        fi
    fi
    reqs="$HELI_ROOT/$HELI_REQS"
    if [ "$HELI_SYSTEM_ROS" = 1 ]; then  # drop the ROS wheels: the sourced install has them
        reqs="$HELI_VENV/.reqs-no-ros.txt"
        grep -hv '^ros-jazzy-' "$HELI_ROOT/requirements.txt" "$HELI_ROOT/$HELI_REQS" | grep -v '^-r ' > "$reqs"
    fi
    editable=()
    for pkg in "$HELI_ROOT"/src/*/setup.py; do editable+=(-e "src/$(basename "$(dirname "$pkg")")"); done
    (cd "$HELI_ROOT" && "$HELI_VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
        -r "$reqs" "${editable[@]}") 2>&1 \
        | { grep -v "^WARNING: Location '.*' is ignored" || true; } >&2
    # compile the IRLC step, the plant's, the quantizer's and the batch loop once into numba's cache, so no node
    # and no batch run pays it (the batch loop compiles on its first call: one short run of each kind)
    "$HELI_VENV/bin/python" -c "import heli_control.irlc, heli_control.quantizer_kernel, heli_sim.plant_kernel
from heli_control.experiment import Scenario, run
run('irlc', Scenario(duration=0.01)); run('pd', Scenario(duration=0.01))" >&2
    echo "$HELI_STAMP_WANT" > "$HELI_STAMP_FILE"
    echo "heli: environment ready" >&2
fi
HELI_PY="$HELI_VENV/bin/python"
HELI_BIN="$HELI_VENV/bin/heli"  # the console entry point of heli_bringup
