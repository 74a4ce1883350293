"""Scene files shipped with ftc-plant (`default.toml` documents every key and its default)."""

from __future__ import annotations

from pathlib import Path

DEFAULT_SCENE_FILE = Path(__file__).with_name("default.toml")
