"""Where the MJCF assets live, installed or in a source checkout."""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def assets_dir() -> Path:
    """The `assets/` folder: `duet_envs/assets` in a wheel, the repository's `assets/` in a checkout."""
    for candidate in (_PACKAGE_DIR / "assets", _PACKAGE_DIR.parent / "assets"):
        if (candidate / "scenes" / "arena.xml").is_file():
            return candidate
    raise FileNotFoundError(
        f"duet-envs assets not found next to {_PACKAGE_DIR}: reinstall the package "
        "(`pip install duet-envs`) or run from a checkout that has assets/scenes/arena.xml")


def asset_path(relative: str) -> Path:
    path = assets_dir() / relative
    if not path.is_file():
        raise FileNotFoundError(f"asset {relative!r} not found in {assets_dir()}")
    return path
