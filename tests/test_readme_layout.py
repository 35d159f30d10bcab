"""The README's layout section names every room of bench/ and analysis/ and every module in it, and nothing else."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bench", "analysis")
#: Folders the interpreter and the install make inside a room: __pycache__, and the compiled
#: functions setup.py builds (analysis/base/_built, .gitignore'd).
GENERATED = {"__pycache__", "_built"}


def _layout() -> str:
    text = (ROOT / "README.md").read_text()
    return text.split("## Layout", 1)[1].split("\n## ", 1)[0]


def _bullets() -> dict[str, str]:
    """``<package>/<room>`` -> its bullet's text (``bench/<room>/``, ``analysis/<room>/``)."""
    found = {}
    for bullet in re.split(r"\n- ", _layout())[1:]:
        m = re.match(r"`(bench|analysis)/(\w+)/`", bullet)
        if m:
            found[f"{m.group(1)}/{m.group(2)}"] = bullet.split("\n\n")[0]
    return found


def _rooms() -> dict[str, set[str]]:
    """Each subpackage of bench/ and analysis/ and the names of its modules and sub-packages (data folders too)."""
    rooms = {}
    for package in PACKAGES:
        for room in sorted(p for p in (ROOT / package).iterdir() if (p / "__init__.py").is_file()):
            names = {p.stem for p in room.glob("*.py") if p.stem != "__init__"}
            # not the caches Python and the install write beside the sources (never committed)
            names |= {p.name for p in room.iterdir() if p.is_dir() and p.name not in GENERATED}
            rooms[f"{package}/{room.name}"] = names
    return rooms


def test_every_room_has_a_bullet_and_every_bullet_a_room():
    assert set(_bullets()) == set(_rooms())


def test_each_bullet_names_exactly_its_rooms_modules():
    rooms, bullets = _rooms(), _bullets()
    for room, names in rooms.items():
        named = set(re.findall(r"`([\w]+)/?`", bullets[room])) - {room.split("/")[1]}
        # a sub-package's own modules may be listed in its parentheses
        nested = set()
        for sub in (ROOT / room).iterdir():
            if (sub / "__init__.py").is_file():
                nested |= {p.stem for p in sub.glob("*.py") if p.stem != "__init__"}
        assert names <= named, f"{room}/: README leaves out {sorted(names - named)}"
        assert named <= names | nested, f"{room}/: README names {sorted(named - names - nested)}, not in the tree"
