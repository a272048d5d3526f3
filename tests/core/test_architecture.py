"""The layers of docs/architecture.md, checked against the code's imports.

Every ``import`` in ``studykit/`` — at module level or inside a function, since a lazy import
is still a dependency — must point to the importing module's own floor or one below it, the
packages must form no import cycle, and ``studykit.analysis`` must stand apart (pandas, SciPy,
matplotlib and the shared error and file helpers only). The floors are the table in
docs/architecture.md; this test parses that table, so the document cannot drift from the code.
"""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "studykit"
DOC = ROOT / "docs" / "architecture.md"

#: Modules every floor may use (standard-library-only helpers).
BASE = {"errors", "_atomic", "_response_columns"}
#: The floor of the package that stands apart (``analysis``): it may import only BASE, and
#: any floor may import it.
APART = -2


def _floors() -> dict[str, int]:
    """``{top-level module: floor}`` from the table in docs/architecture.md
    (rows ``| 3 | `framing` | ...``)."""
    floors: dict[str, int] = {}
    for line in DOC.read_text(encoding="utf-8").splitlines():
        m = re.match(r"\|\s*(\d+|—)\s*\|([^|]*)\|", line)
        if m:
            for name in re.findall(r"`([\w.]+)/?`", m.group(2)):
                floors[name.split(".")[-1]] = APART if m.group(1) == "—" else int(m.group(1))
    return floors


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """Absolute names of the studykit modules ``path`` imports, with line numbers."""
    return _imports_of(path.read_text(encoding="utf-8"), _module_name(path), path.name == "__init__.py")


def _imports_of(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    package = module if is_package else module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "studykit"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "studykit":
                continue
            if node.module is None or target == "studykit":  # `from . import scene` names modules
                found += [(node.lineno, f"{target}.{a.name}") for a in node.names
                          if not a.name.startswith("__")]  # `from .. import __version__`
            else:
                found.append((node.lineno, target))
    return found


def _layer(module: str, floors: dict[str, int]) -> tuple[str, int] | None:
    """(top-level part, floor) of a studykit module; command-line modules sit on the top floor."""
    parts = module.split(".")
    if len(parts) == 1:
        return None  # the lazy top-level __init__
    top = parts[1]
    if parts[-1] in ("cli", "__main__"):
        return top, max(floors.values())
    if top in BASE:
        return top, -1
    return top, floors.get(top, -99)


def _edges():
    floors = _floors()
    for path in sorted(PACKAGE.rglob("*.py")):
        src = _module_name(path)
        for lineno, target in _imports(path):
            yield path, lineno, src, target, floors


def test_the_document_names_every_top_level_module():
    floors = _floors()
    tops = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
            if (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists())) and p.stem != "__init__"}
    missing = sorted(t for t in tops - floors.keys() - BASE if t not in ("cli", "__main__"))
    assert not missing, f"docs/architecture.md's layer table does not place {missing}"


def test_imports_point_down_the_layers():
    bad = []
    for path, lineno, src, target, floors in _edges():
        a, b = _layer(src, floors), _layer(target, floors)
        if a is None or b is None or a[0] == b[0] or b[0] in BASE or b[1] == APART:
            continue
        if a[1] == APART:
            bad.append(f"{path.relative_to(ROOT)}:{lineno}: {src} imports {target} ({a[0]} stands apart)")
        elif b[1] > a[1]:
            bad.append(f"{path.relative_to(ROOT)}:{lineno}: {src} (floor {a[1]}) imports {target} (floor {b[1]})")
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_no_import_cycle_between_packages():
    graph: dict[str, set[str]] = defaultdict(set)
    for _path, _lineno, src, target, floors in _edges():
        a, b = _layer(src, floors), _layer(target, floors)
        if a and b and a[0] != b[0] and src.split(".")[-1] not in ("cli", "__main__"):
            graph[a[0]].add(b[0])
    seen: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        seen[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if seen.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in seen and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        seen[node] = 2
        return None

    for node in sorted(graph):
        if node not in seen and (cycle := visit(node)):
            pytest.fail("import cycle between packages: " + " -> ".join(cycle))


def _violation(src: str, target: str) -> bool:
    floors = _floors()
    a, b = _layer(src, floors), _layer(target, floors)
    return b[1] > a[1]


def test_the_checker_resolves_relative_imports_and_sees_violations():
    """The checker itself, on snippets: relative imports resolve to absolute names, an upward
    import is a violation, a downward one and the CLI floor's imports are not."""
    lazy = "def f():\n    from ..planner import plan\n    from .. import model\n"
    assert [t for _, t in _imports_of(lazy, "studykit.scene._scene", False)] == ["studykit.planner", "studykit.model"]
    assert [t for _, t in _imports_of("from .core import x\n", "studykit.planner", True)] == ["studykit.planner.core"]
    assert _violation("studykit.geometry", "studykit.planner")
    assert not _violation("studykit.planner.core", "studykit.geometry")
    assert not _violation("studykit.flight.cli", "studykit.pipeline.workflow")
    assert _layer("studykit.analysis.stats", _floors())[1] == APART
