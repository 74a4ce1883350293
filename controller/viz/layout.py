"""The Foxglove layout shipped as docs/foxglove-layout.json, made from the channels' topics.

    python -m controller.viz.layout > docs/foxglove-layout.json

A 3D panel on `/fleet/scene` seen from above, plots of γ̂ and of the gain of every robot, the
modes over time, the status table and the event log. The file is the JSON that Foxglove's
"Import from file…" in the Layouts menu reads (`configById` and a `layout` tree of panel ids);
a test keeps it equal to what this module makes for the default formation. Pure: knows nothing
of Foxglove's SDK, Zenoh or files.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from controller.core.formation import default_formation
from controller.viz.topics import TOPIC_EVENTS, TOPIC_SCENE, TOPIC_STATUS, WORLD

SCENE_PANEL = "3D!ftc-scene"
GAMMA_PANEL = "Plot!ftc-gamma"
GAIN_PANEL = "Plot!ftc-gain"
MODES_PANEL = "StateTransitions!ftc-modes"
TABLE_PANEL = "Table!ftc-status"
EVENTS_PANEL = "RosOut!ftc-events"  # the Log panel's id in layout files


def _series(robots: Sequence[str], field: str) -> list[dict[str, Any]]:
    return [
        {
            "value": f"{TOPIC_STATUS}.robots.{rid}.{field}",
            "enabled": True,
            "timestampMethod": "receiveTime",
            "label": rid,
        }
        for rid in robots
    ]


def _plot(title: str, robots: Sequence[str], field: str, **extra: Any) -> dict[str, Any]:
    return {
        "title": title,
        "paths": _series(robots, field),
        "showLegend": True,
        "legendDisplay": "floating",
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        **extra,
    }


def layout(robots: Sequence[str]) -> dict[str, Any]:
    return {
        "configById": {
            SCENE_PANEL: {
                "followTf": WORLD,
                "followMode": "follow-none",
                "cameraState": {
                    "perspective": False,
                    "distance": 14,
                    "phi": 0,
                    "thetaOffset": 0,
                    "target": [2, 0, 0],
                    "targetOffset": [0, 0, 0],
                    "targetOrientation": [0, 0, 0, 1],
                    "fovy": 45,
                    "near": 0.5,
                    "far": 5000,
                },
                "scene": {"enableStats": False},
                "transforms": {"showLabel": False, "axisScale": 0.5},
                "topics": {TOPIC_SCENE: {"visible": True}},
                "layers": {
                    "grid": {
                        "layerId": "foxglove.Grid",
                        "instanceId": "grid",
                        "label": "Grid (1 m)",
                        "visible": True,
                        "frameLocked": True,
                        "size": 20,
                        "divisions": 20,
                        "lineWidth": 1,
                        "color": "#248eff40",
                        "position": [0, 0, 0],
                        "rotation": [0, 0, 0],
                    }
                },
            },
            GAMMA_PANEL: _plot("γ̂: estimated loss", robots, "gamma_est", minYValue=0, maxYValue=1),
            GAIN_PANEL: _plot("gain x", robots, "gain", minYValue=0),
            MODES_PANEL: {
                "paths": [
                    {"value": f"{TOPIC_STATUS}.robots.{rid}.mode", "label": rid} for rid in robots
                ],
                "isSynced": True,
            },
            TABLE_PANEL: {"topicPath": f"{TOPIC_STATUS}.rows"},
            EVENTS_PANEL: {"searchTerms": [], "minLogLevel": 1, "topicToRender": TOPIC_EVENTS},
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {
            "direction": "row",
            "first": SCENE_PANEL,
            "second": {
                "direction": "column",
                "first": {"direction": "row", "first": GAMMA_PANEL, "second": GAIN_PANEL},
                "second": {
                    "direction": "column",
                    "first": MODES_PANEL,
                    "second": {"direction": "row", "first": TABLE_PANEL, "second": EVENTS_PANEL},
                    "splitPercentage": 35,
                },
                "splitPercentage": 40,
            },
            "splitPercentage": 50,
        },
    }


def text(robots: Sequence[str] | None = None) -> str:
    """The layout file's text for `robots` (default: the paper's formation)."""
    chosen = robots if robots is not None else default_formation().robots
    return json.dumps(layout(chosen), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    print(text(), end="")
