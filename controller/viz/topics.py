"""The view's topic and frame names, shared by the channels, the ros2 profile and the layout.

Knows nothing of Foxglove or Zenoh.
"""

from __future__ import annotations

WORLD = "world"  # the fixed frame: the plant's world frame
TOPIC_TF = "/tf"
TOPIC_SCENE = "/fleet/scene"
TOPIC_STATUS = "/controller/status"
TOPIC_EVENTS = "/controller/events"
TOPIC_FAULTS = "/plant/faults"


def pose_topic(robot: str) -> str:
    return f"/robots/{robot}/pose"


def true_pose_topic(robot: str) -> str:
    return f"/robots/{robot}/pose_true"


def desired_frame(robot: str) -> str:
    return f"{robot}/desired"
