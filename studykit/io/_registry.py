"""The one registry of file formats: parse and export functions keyed by format name and
file suffix, with content sniffing where several formats share a suffix (``.json``,
``.csv``, ``.txt``). One way: the format modules only expose their ``FORMATS``
(:class:`~studykit.io._format.FormatSpec`); this module imports them and assembles the
registry, as trimesh assembles its loaders."""

from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Callable
from pathlib import Path

from ..errors import FormatError
from ..shot import Shot
from ._common import ImportOptions, read_text
from ._format import FormatSpec

__all__ = ["FORMAT_MODULES", "FormatInfo", "formats", "load_shots", "load_shot", "format_for", "exporter"]

#: The format modules, in the order :func:`formats` lists them. Each exposes a ``FORMATS``
#: tuple of :class:`~studykit.io._format.FormatSpec`; adding a format = a module with its
#: ``FORMATS`` and its name here. Imported on first use (pymavlink, lxml load only then).
FORMAT_MODULES = ("session", "trajectory", "earthstudio", "kml", "litchi", "qgc", "wpml")


@dataclasses.dataclass(frozen=True)
class FormatInfo:
    """A registered format: ``name``, file ``suffixes``, what it is, whether studykit can
    load and/or export it, and its format-specific import ``options``."""

    name: str
    suffixes: tuple[str, ...]
    description: str
    can_load: bool
    can_export: bool
    options: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class _Format:
    info: FormatInfo
    load: Callable[[Path, ImportOptions], list[Shot]] | None
    export: Callable | None
    sniff: Callable[[str], bool] | None


@functools.cache
def _formats() -> dict[str, _Format]:
    """The registry, assembled from the format modules' ``FORMATS`` (once)."""
    out: dict[str, _Format] = {}
    for module_name in FORMAT_MODULES:
        module = importlib.import_module(f"{__package__}.{module_name}")
        for spec in module.FORMATS:
            if not isinstance(spec, FormatSpec):
                raise FormatError(f"{module.__name__}.FORMATS holds {spec!r}; expected FormatSpec entries")
            if spec.name in out:
                raise FormatError(f"format {spec.name!r} of {module.__name__} is already defined by another module")
            info = FormatInfo(
                spec.name, tuple(x.lower() for x in spec.suffixes), spec.description,
                spec.load is not None, spec.export is not None, tuple(spec.options),
            )
            out[spec.name] = _Format(info, spec.load, spec.export, spec.sniff)
    return out


def formats() -> tuple[FormatInfo, ...]:
    """Every format, in the order of :data:`FORMAT_MODULES`."""
    return tuple(f.info for f in _formats().values())


def _by_name(name: str) -> _Format:
    registry = _formats()
    if name not in registry:
        raise FormatError(f"unknown format {name!r}; expected one of {sorted(registry)}")
    return registry[name]


def format_for(path: Path | str, format: str | None = None, *, need: str = "load") -> str:
    """The format name of ``path``: ``format`` if given, else by suffix, sniffing the content
    when several formats share the suffix."""
    registry = _formats()
    path = Path(path)
    if format is not None:
        f = _by_name(format)
        if (need == "load" and f.load is None) or (need == "export" and f.export is None):
            able = sorted(n for n, g in registry.items() if (g.load if need == "load" else g.export))
            raise FormatError(f"format {format!r} cannot {need}; formats that can: {able}")
        return format
    suffix = path.suffix.lower()
    cands = [
        f for f in registry.values()
        if suffix in f.info.suffixes and (f.load if need == "load" else f.export) is not None
    ]
    if not cands:
        known = sorted({s for f in registry.values() for s in f.info.suffixes if (f.load if need == "load" else f.export)})
        raise FormatError(f"{path}: cannot tell the format from suffix {suffix!r}; expected one of {known} or format=...")
    if len(cands) == 1 or need == "export":
        return cands[0].info.name
    text = read_text(path)
    for f in cands:
        if f.sniff is not None and f.sniff(text):
            return f.info.name
    raise FormatError(
        f"{path}: content matches none of the {suffix} formats {[f.info.name for f in cands]}; "
        "pass format=... if you know which it is"
    )


def load_shots(path, format: str | None = None, *, origin=None, **options) -> list[Shot]:
    """All shots in a file (a KML with several tours, a session file, ...).

    ``format``: a name from :func:`formats` (default: by suffix and content). ``origin``: the
    geodetic origin of the local frame (a GeoOrigin or ``(lat_deg, lon_deg, alt_m)``);
    ``options``: see :class:`~studykit.io._common.ImportOptions` and each format's
    ``FormatInfo.options``.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: no such file")
    name = format_for(path, format)
    f = _formats()[name]
    opts = ImportOptions.make(origin=origin, **options)
    opts.check_extra(name, f.info.options)
    shots = f.load(path, opts)
    if not shots:
        raise FormatError(f"{path}: no shot found in this {name} file")
    return shots


def load_shot(path, format: str | None = None, *, origin=None, shot=None, **options) -> Shot:
    """The one shot in a file; ``shot`` picks one (by ``shot_id`` or index) from a file with
    several. Same arguments as :func:`load_shots`."""
    shots = load_shots(path, format, origin=origin, **options)
    if shot is None:
        if len(shots) > 1:
            raise FormatError(
                f"{path}: holds {len(shots)} shots {[s.shot_id for s in shots]}; use load_shots() or pass "
                "shot=<shot_id or index>"
            )
        return shots[0]
    if isinstance(shot, int):
        if not -len(shots) <= shot < len(shots):
            raise FormatError(f"{path}: shot={shot} out of range; the file has {len(shots)} shots")
        return shots[shot]
    for s in shots:
        if s.shot_id == shot:
            return s
    raise FormatError(f"{path}: no shot {shot!r}; the file has {[s.shot_id for s in shots]}")


def exporter(name: str):
    """The export function of format ``name`` (None if it cannot export)."""
    return _by_name(name).export
