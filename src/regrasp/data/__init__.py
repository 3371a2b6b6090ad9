"""Scenes shipped with regrasp, addressable by name (`regrasp inspect demo`)."""

from __future__ import annotations

from pathlib import Path

from ..errors import SceneError

_HERE = Path(__file__).resolve().parent
BUILTIN_SCENES = {"demo": _HERE / "demo-mallet.json"}


def resolve_scene(name_or_path: str) -> Path:
    """A scene file path: a built-in name (see `BUILTIN_SCENES`) or a path as given."""
    if name_or_path in BUILTIN_SCENES:
        return BUILTIN_SCENES[name_or_path]
    path = Path(name_or_path)
    if not path.exists() and path.suffix == "" and "/" not in name_or_path:
        raise SceneError("/", f"no scene file {name_or_path!r} and no built-in scene of that name",
                         value=name_or_path, allowed=f"a path or one of {sorted(BUILTIN_SCENES)}")
    return path
