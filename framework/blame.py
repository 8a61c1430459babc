"""Which frame of a traceback is the plugin's own code.

A failure line names the place a plugin author can fix: the deepest frame of the
traceback in code that is neither the framework (``mtjo_bench.framework``), nor the
standard library, nor an installed library (``site-packages``: numpy, pandas, ...).
The built-in plugins, and the modules the ``mtjo_bench`` entry points name (a third-party
plugin installed into site-packages), count as plugin code wherever they are installed.  When a
traceback has no such frame, callers fall back to what they named before.  The
top package ``mtjo_bench`` (the contract checks of ``mtjo_bench.testing``) is the
framework's too.
"""

from __future__ import annotations

import functools
import importlib.util
import re
import sysconfig
import traceback
from importlib import metadata
from pathlib import Path
from typing import Iterable

__all__ = ["is_plugin_code", "plugin_frame", "frames_of_text", "where"]

_FRAMEWORK_DIR = Path(__file__).resolve().parent
_BUILTIN_PLUGINS_DIR = _FRAMEWORK_DIR.parent / "plugins"
#: the top package (mtjo_bench/__init__.py, testing.py) in a source checkout; installed, it holds the framework
_PACKAGE_DIR = _FRAMEWORK_DIR.parent / "mtjo_bench"
_LIBRARY_DIRS = tuple(dict.fromkeys(Path(p).resolve() for key in ("stdlib", "platstdlib")
                                    if (p := sysconfig.get_paths().get(key))))
_INSTALLED = ("site-packages", "dist-packages")


@functools.cache
def _installed_plugin_roots() -> tuple[Path, ...]:
    """Where the top-level modules of the ``mtjo_bench`` entry points live (a package's folder,
    a module's file): a plugin installed into site-packages is plugin code there too."""
    roots = []
    for ep in metadata.entry_points(group="mtjo_bench"):
        top = ep.value.split(":")[0].strip().split(".")[0]
        if top == "mtjo_bench":
            continue
        try:
            spec = importlib.util.find_spec(top)  # a top-level name: found, not imported
        except (ImportError, ValueError):
            continue
        if spec is None:
            continue
        if spec.submodule_search_locations:
            roots += [Path(p).resolve() for p in spec.submodule_search_locations]
        elif spec.origin and not spec.origin.startswith("<"):
            roots.append(Path(spec.origin).resolve())
    return tuple(dict.fromkeys(roots))


def is_plugin_code(filename: str) -> bool:
    """Whether ``filename`` holds plugin code (see the module docstring)."""
    if not filename or filename.startswith("<"):  # "<string>", "<frozen runpy>", ...
        return False
    path = Path(filename).resolve()
    if path.is_relative_to(_BUILTIN_PLUGINS_DIR):
        return True
    if any(path == root or path.is_relative_to(root) for root in _installed_plugin_roots()):
        return True
    if path.is_relative_to(_FRAMEWORK_DIR) or path.is_relative_to(_PACKAGE_DIR) or any(path.is_relative_to(d) for d in _LIBRARY_DIRS):
        return False
    return not any(part in _INSTALLED for part in path.parts)


def plugin_frame(frames: Iterable[traceback.FrameSummary]) -> traceback.FrameSummary | None:
    """The deepest (last) of ``frames`` in plugin code, else None."""
    return next((f for f in reversed(list(frames)) if is_plugin_code(f.filename)), None)


_FRAME_LINE = re.compile(r'^[ |+]*File "(?P<file>[^"]+)", line (?P<line>\d+), in (?P<name>.+)$')


def frames_of_text(text: str) -> list[traceback.FrameSummary]:
    """The frames of the last traceback in a formatted traceback ``text`` (as stored with a failed run)."""
    lines = (text or "").splitlines()
    headers = [i for i, line in enumerate(lines) if "Traceback (most recent call last)" in line]
    if not headers:
        return []
    out = []
    for line in lines[headers[-1] + 1:]:
        m = _FRAME_LINE.match(line)
        if m:
            out.append(traceback.FrameSummary(m["file"], int(m["line"]), m["name"].strip(), lookup_line=False))
        elif line and not line[0].isspace():  # the exception line: the frames are over
            break
    return out


def where(frame: traceback.FrameSummary) -> str:
    """``"in NAME, FILE:LINE"`` for a failure line."""
    return f"in {frame.name}, {Path(frame.filename).name}:{frame.lineno}"
