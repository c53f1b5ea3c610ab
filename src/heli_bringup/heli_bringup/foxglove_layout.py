"""The Foxglove layout shipped as ``config/foxglove_layout.json``, built from the graph's one home of each
fact (topics, the controller's internal labels, the constraint Kc), so the file cannot drift from them:
``python -m heli_bringup.foxglove_layout`` rewrites it, and a test checks the shipped file equals this.

Panels (docs/live-view.md, "Live view"): pitch and yaw against x_d, each plot's y range ±Kc (the IBLF constraint: the
trace must stay inside the plot); u and H(u) per axis; z1; the adaptive estimates κ̂, ζ̂; the critic and
actor weight norms; the diagnostics; the parameter panel; and a 3D panel of the Aero 2 (heli_foxglove.scene: the
machine, the reference's ghost, the bounds), following the world frame.  Every plot's x axis is the message's log
time: plant time in lockstep (the live view broadcasts it), the receive time in real time.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from heli_control.controllers import internal_labels
from heli_control.irlc import IRLCParams
from heli_foxglove.scene import SCENE_TOPIC, TRANSFORMS_TOPIC
from heli_msgs_py import aero2_geometry as geo
from heli_msgs_py.interface import TOPICS

__all__ = ["layout", "LAYOUT_FILE", "main"]

LAYOUT_FILE = "foxglove_layout.json"
AXES = ("pitch", "yaw")


def _path(topic: str, field: str, label: str) -> dict:
    return {"value": f"{TOPICS[topic]}.{field}", "enabled": True, "timestampMethod": "receiveTime", "label": label}


def _plot(title: str, paths: list[dict], y_range: tuple[float, float] | None = None) -> dict:
    cfg = {"foxglovePanelTitle": title, "paths": paths, "showLegend": True, "legendDisplay": "floating",
           "showXAxisLabels": True, "showYAxisLabels": True, "isSynced": True, "xAxisVal": "timestamp"}
    if y_range is not None:
        cfg["minYValue"], cfg["maxYValue"] = y_range
    return cfg


def _state(label: str) -> str:
    return f"data[{internal_labels('irlc').index(label)}]"


def layout() -> dict:
    kc = IRLCParams().kc
    panels: dict[str, dict] = {}
    for i, axis in enumerate(AXES):
        panels[f"Plot!{axis}"] = _plot(f"{axis} (rad): x and x_d; y range ±Kc = ±{kc[i]:g}", [
            _path("joint_states", f"position[{i}]", axis), _path("reference", f"position[{i}]", f"x_d {axis}")],
            (-kc[i], kc[i]))
        panels[f"Plot!u_{axis}"] = _plot(f"{axis}: u and H(u) (V)", [
            _path("voltage_command", f"data[{i}]", "u"), _path("voltage_quantized", f"data[{i}]", "H(u)")])
    panels["Plot!z1"] = _plot("z1 = x - x_d (rad)", [_path("controller_state", _state(f"z1_{a}"), f"z1 {a}")
                                                     for a in AXES])
    panels["Plot!estimates"] = _plot("adaptive estimates", [
        _path("controller_state", _state("kappa_hat"), "κ̂"), _path("controller_state", _state("zeta_hat"), "ζ̂")])
    panels["Plot!weights"] = _plot("weight norms", [
        _path("controller_state", _state("critic_weight_norm"), "|W_c|"),
        _path("controller_state", _state("actor_weight_norm"), "|W_a|")])
    panels["DiagnosticSummary!diagnostics"] = {"foxglovePanelTitle": "diagnostics",
                                               "topicToRender": TOPICS["diagnostics"],
                                               "minLevel": 0, "pinnedIds": [], "hardwareIdFilter": ""}
    panels["Parameters!parameters"] = {"foxglovePanelTitle": "parameters (set them here)"}
    panels["3D!aero2"] = _three_d()

    def split(direction: str, first, second, percent: float = 50.0) -> dict:
        return {"direction": direction, "first": first, "second": second, "splitPercentage": percent}

    tracking = split("column", split("column", "Plot!pitch", "Plot!yaw"), split("column", "Plot!u_pitch", "Plot!u_yaw"))
    learning = split("column", split("column", "Plot!z1", "Plot!estimates", 50.0),
                     split("column", "Plot!weights", split("row", "DiagnosticSummary!diagnostics",
                                                            "Parameters!parameters")), 50.0)
    return {"configById": panels, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": split("row", "3D!aero2", split("row", tracking, learning, 60.0), 30.0)}


def _three_d() -> dict:
    """The 3D panel: the world frame fixed, the camera a little above the pivot, front-left of the machine."""
    return {"foxglovePanelTitle": "Aero 2: measured (solid), reference (ghost), bounds ±Kc",
            "followMode": "follow-pose", "followTf": "world",
            "cameraState": {"perspective": True, "distance": 1.1, "phi": 65.0, "thetaOffset": 35.0,
                            "target": [0.0, 0.0, geo.PIVOT_HEIGHT], "targetOffset": [0.0, 0.0, 0.0],
                            "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01, "far": 100.0},
            "scene": {"transforms": {"showLabel": True, "axisScale": 0.5}},
            "topics": {SCENE_TOPIC: {"visible": True}, TRANSFORMS_TOPIC: {"visible": True}},
            "layers": {"grid": {"layerId": "foxglove.Grid", "visible": True, "frameLocked": True, "label": "table",
                                "instanceId": "grid", "size": 1.0, "divisions": 10, "lineWidth": 1.0,
                                "color": "#9aa0a6", "position": [0.0, 0.0, 0.0], "rotation": [0.0, 0.0, 0.0],
                                "order": 1}}}


def text() -> str:
    return json.dumps(layout(), indent=2, ensure_ascii=False) + "\n"


def main(argv=None) -> int:
    """Write the layout into the config directory (or the file given)."""
    from .paths import config_dir

    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else config_dir() / LAYOUT_FILE
    out.write_text(text(), encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
