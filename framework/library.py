"""The built-in scenario library: experiment, environment and fleet files shipped as package data.

The repository's top-level ``scenarios/`` folder installs as the data package
``mtjo_bench.scenarios`` (a package-dir mapping in ``pyproject.toml``), so a wheel
installed anywhere carries the same files a checkout has.  A built-in file is
addressed by its name relative to that folder, without ``.toml``::

    mtjo-bench run demo                # scenarios/demo.toml
    mtjo-bench run paper/comparison    # scenarios/paper/comparison.toml
    environment = "scenario1"          # scenarios/env/scenario1.toml
    fleet = "two_uav"                  # scenarios/fleet/two_uav.toml

A path that exists always wins over a built-in name.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Mapping

from .errors import ConfigError

__all__ = ["BuiltinFile", "builtin_root", "builtins", "experiment_path", "data_file", "data_kind", "article", "KIND_FOLDERS"]

#: folder of each kind of data file inside the library ("" = top level and any other folder)
KIND_FOLDERS: dict[str, str] = {"environment": "env", "fleet": "fleet"}


@dataclass(frozen=True)
class BuiltinFile:
    """One file of the library: its kind, its name and the first line that describes it."""

    kind: str  # "experiment", "environment" or "fleet"
    name: str  # what a user types
    path: Path
    description: str


def builtin_root() -> Path:
    """The folder holding the built-in files (the checkout's ``scenarios/`` in an editable install)."""
    return Path(str(resources.files("mtjo_bench.scenarios")))


#: top-level keys that make a file outside ``env/`` and ``fleet/`` an environment or a fleet
_DATA_KEYS = {"environment": {"extent", "terrain", "zones", "wind"}, "fleet": {"uavs"}}


def article(word: str) -> str:
    """"an" or "a" for one of the file kinds ("an environment", "a fleet", "an experiment")."""
    return "an" if word[:1] in "aeiou" else "a"


def data_kind(data: Mapping[str, object]) -> str | None:
    """"environment" or "fleet" for a file's content that is one (no ``algorithms``, and that
    kind's keys), else None."""
    if "algorithms" in data:
        return None
    return next((k for k, keys in _DATA_KEYS.items() if keys & data.keys()), None)


def _classify(path: Path, kind: str) -> tuple[str, str]:
    """(kind, description) of a library file; a file placed among the experiments that has no
    ``algorithms`` and an environment's or a fleet's keys is that kind of file."""
    text = path.read_text(encoding="utf-8")
    if kind == "experiment":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError:  # a broken built-in is reported when it is used
            data = {}
        kind = data_kind(data) or kind
        desc = data.get("description")
        if kind == "experiment" and isinstance(desc, str) and desc:
            return kind, desc
    return kind, _first_comment(text)


def _first_comment(text: str) -> str:
    for line in text.splitlines():
        if line.startswith("#"):
            return line.lstrip("#").strip()
    return ""


def builtins(kind: str | None = None) -> list[BuiltinFile]:
    """Every built-in file (of ``kind`` if given), sorted by kind and name."""
    root = builtin_root()
    out: list[BuiltinFile] = []
    data_dirs = {v: k for k, v in KIND_FOLDERS.items()}
    for path in sorted(root.rglob("*.toml")):
        rel = path.relative_to(root)
        placed = data_dirs.get(rel.parts[0], "experiment") if len(rel.parts) > 1 else "experiment"
        k, description = _classify(path, placed)
        if kind is not None and k != kind:
            continue
        name = rel.stem if k == placed != "experiment" else rel.with_suffix("").as_posix()
        out.append(BuiltinFile(k, name, path, description))
    order = {"experiment": 0, "environment": 1, "fleet": 2}
    return sorted(out, key=lambda b: (order[b.kind], b.name))


def _names(kind: str) -> str:
    return ", ".join(b.name for b in builtins(kind))


def experiment_path(arg: str | Path) -> Path:
    """``arg`` itself if it is a file, else the built-in experiment of that name."""
    p = Path(arg)
    if p.is_file():
        return p
    name = str(arg).removesuffix(".toml")
    for b in builtins():
        if b.name == name and b.kind == "experiment":
            return b.path
        if b.name == name:
            raise ConfigError(f"{arg}: a built-in {b.kind}, not an experiment; an experiment uses it as "
                              f"params = {{ {b.kind} = \"{b.name}\" }} of an offshore problem "
                              "(`mtjo-bench scenarios` lists the experiments)")
    raise ConfigError(f"{arg}: no such experiment file and no built-in experiment of that name; give the "
                      f"path of a .toml file or one of the built-ins: {_names('experiment')} "
                      "(`mtjo-bench scenarios` lists them)")


def data_file(kind: str, value: str, base_dir: str | Path | None) -> Path:
    """Resolve a ``kind`` ("environment" or "fleet") file: a path relative to ``base_dir``, else a built-in name."""
    path = Path(base_dir or ".") / value
    try:
        if path.is_file():
            return path
    except OSError as e:  # a name too long (a symlink loop reads as "not a file"): said for this field
        shown = repr(value) if len(value) <= 120 else f"{value[:60]!r}... ({len(value)} characters)"
        raise ConfigError(f"{kind} = {shown}: cannot use that path ({e.strerror or e}); give the path of a "
                          f"TOML file or one of: {_names(kind)}") from None
    name = value.removesuffix(".toml")
    for b in builtins(kind):
        if b.name == name:
            return b.path
    what = ("is a folder, not a file" if path.is_dir() else "is not a regular file" if path.exists()
            else "does not exist")
    raise ConfigError(
        f"{kind} = {value!r}: {path} {what} (paths are relative to the experiment file's folder) and there is no "
        f"built-in {kind} of that name; give the path of a TOML file or one of: {_names(kind)}")
