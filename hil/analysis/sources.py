"""The digest of the sources a generated document was computed from.

A generated document (``docs/results_sensing.md``, ``docs/results_vehicle/manoeuvres.md``) carries
:func:`sources_digest` of the modules it was computed by; its test recomputes the digest and fails
when a source changed since the document was written.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.util
from pathlib import Path

DIGEST_HEX_DIGITS = 16


def source_files(modules, patterns=("*.py",)) -> list[tuple[str, Path]]:
    """``(name, path)`` of every source of ``modules`` (dotted names), in their order: a module's
    file, or for a package every file under its directory matching one of ``patterns``, sorted."""
    out = []
    for name in modules:
        path = Path(importlib.import_module(name).__file__)
        if path.name == "__init__.py":
            files = sorted({f for pattern in patterns for f in path.parent.rglob(pattern)})
            out += [(f"{name}/{f.relative_to(path.parent)}", f) for f in files]
        else:
            out.append((name, path))
    return out


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def imported_closure(modules, package: str = "firmware_py", roots=()) -> tuple[str, ...]:
    """The modules of ``package`` that the sources of ``modules`` import, directly or through each
    other (read from their source, not by importing them), with ``roots`` (modules of ``package``
    loaded by name, which no import statement shows: the calibrations) and theirs, sorted: what
    a document computed by ``modules`` depends on of ``package``, and nothing else of it (a
    change to a module none of them imports leaves the document fresh)."""
    found: set[str] = set(roots)
    todo = [path for _, path in source_files(modules)] + [
        Path(importlib.import_module(r).__file__) for r in roots
    ]
    prefix = package + "."
    while todo:
        tree = ast.parse(todo.pop().read_text(encoding="utf-8"))
        names = []
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                if node.module == package:  # from firmware_py import dem: the submodules named
                    names += [f"{package}.{a.name}" for a in node.names if _is_module(f"{package}.{a.name}")]
                elif node.module.startswith(prefix):
                    names.append(node.module)
            elif isinstance(node, ast.Import):
                names += [a.name for a in node.names if a.name.startswith(prefix)]
        for name in names:
            if name not in found:
                found.add(name)
                todo.append(Path(importlib.import_module(name).__file__))
    return tuple(sorted(found))


def sources_digest(modules, patterns=("*.py",)) -> str:
    """SHA-256 (:data:`DIGEST_HEX_DIGITS` hex digits) of :func:`source_files`, each by name and bytes."""
    h = hashlib.sha256()
    for name, path in source_files(modules, patterns):
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:DIGEST_HEX_DIGITS]
