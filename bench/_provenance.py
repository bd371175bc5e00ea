"""Which code a bench result measured: the commit it ran at and a hash of every module of
the product (core, calibration, backend, frontend) and of bench/ that the bench had
imported when it saved — the code it ran. The hash is of each module's syntax tree
without docstrings (comments, formatting and documentation do not change it), so that a
result is stale exactly when code it ran has changed since (``tests/test_bench_
provenance.py`` then asks for ``make bench``)."""

from __future__ import annotations

import ast
import hashlib
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("core", "calibration", "backend", "frontend", "bench")
#: bench/'s publishing helpers: they save results and write pages, they measure nothing
PUBLISHING = ("bench/_provenance.py", "bench/_readme.py", "bench/render_pages.py")


def module_hash(path: Path) -> str:
    """sha256 of the module's syntax tree (no line numbers) without its docstrings."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            first = body[0] if body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and \
                    isinstance(first.value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()[:16]


def combined(modules: dict[str, str]) -> str:
    """One hash of the per-module hashes (relative path → hash)."""
    text = "\n".join(f"{k} {v}" for k, v in sorted(modules.items()))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def loaded_modules() -> list[Path]:
    """The product's and bench/'s module files this process has imported."""
    out = set()
    for module in list(sys.modules.values()):
        file = getattr(module, "__file__", None)
        if not file:
            continue
        path = Path(file).resolve()
        try:
            rel = path.relative_to(ROOT)
        except ValueError:
            continue
        if rel.parts[0] in PACKAGES and path.suffix == ".py" and \
                str(rel) not in PUBLISHING:
            out.add(path)
    return sorted(out)


def _commit() -> str:
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], check=True,
                              capture_output=True, text=True).stdout.strip()
        changed = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain",
                                  "--untracked-files=no", "--", *PACKAGES], check=True,
                                 capture_output=True, text=True).stdout.splitlines()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    # code, not the results the benches write beside it
    dirty = [line for line in changed if line.endswith(".py")]
    return head + ("+changes" if dirty else "")


def provenance(*, whole: bool = False) -> dict:
    """What a result records: ``commit`` (``+changes``: uncommitted changes in the
    code), ``code_hash`` and the per-module ``modules`` hashes it is made of. ``whole``:
    every module of the product besides those imported (a bench that measures a server it
    runs as a process of its own)."""
    files = set(loaded_modules())
    if whole:
        files |= {p.resolve() for package in PACKAGES[:4]
                  for p in (ROOT / package).rglob("*.py")}
    modules = {str(p.relative_to(ROOT)): module_hash(p) for p in sorted(files)}
    return {"commit": _commit(), "code_hash": combined(modules), "modules": modules}


def changed(recorded: dict) -> list[str]:
    """The modules of a result's ``provenance`` whose code differs now (or that are
    gone), relative paths; empty: the result measured the code as it is."""
    out = []
    for rel, digest in recorded.get("modules", {}).items():
        path = ROOT / rel
        if not path.exists() or module_hash(path) != digest:
            out.append(rel)
    return out
