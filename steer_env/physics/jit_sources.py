"""Which compiled modules build in which others' code, so that numba's cache cannot serve a
stale build.

numba's ``cache=True`` keys a compiled function by its own source file only: an edit to a
function it inlines from another module (``maths.atan`` into ``kernel.run_row``) leaves the old
machine code in the cache. Each compiled module that imports another physics module writes
down ``COMPILED_AGAINST``, the fingerprint of the ``steer_env.physics`` sources it reaches
through its imports (read off the code, so no list can fall out of step); a test fails until
that value is updated, and the edit that updates it is what makes numba recompile the module.
"""

from __future__ import annotations

import ast
import hashlib
import re
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # steer_env/
PHYSICS = "steer_env.physics."
_MARK = re.compile(r'^COMPILED_AGAINST = "([^"]*)"$', re.M)


def _path(module: str) -> Path:
    return PACKAGE_DIR.parent / (module.replace(".", "/") + ".py")


def _module(path: Path) -> str:
    return ".".join(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)


def compiled_modules() -> list[str]:
    """The modules of ``steer_env`` that hold a ``COMPILED_AGAINST`` line, sorted."""
    return sorted(_module(p) for p in PACKAGE_DIR.rglob("*.py")
                  if _MARK.search(p.read_text(encoding="utf-8")))


def _imports(module: str) -> set[str]:
    """The ``steer_env.physics`` modules that ``module`` imports directly (any import form)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(_path(module).read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module == PHYSICS[:-1]:
            found |= {PHYSICS + a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return {m for m in found if m.startswith(PHYSICS) and _path(m).is_file()}


def sources(module: str) -> tuple[str, ...]:
    """Every ``steer_env.physics`` module ``module`` reaches through its imports, sorted."""
    reached: set[str] = set()
    todo = [module]
    while todo:
        for m in _imports(todo.pop()) - reached:
            reached.add(m)
            todo.append(m)
    reached.discard(module)
    return tuple(sorted(reached))


def source_fingerprint(paths: tuple[Path, ...]) -> str:
    """A short hash of the files ``paths`` (their names and contents)."""
    h = hashlib.sha1()
    for p in paths:
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:12]


def expected(module: str) -> str:
    """The ``COMPILED_AGAINST`` value ``module`` should hold now."""
    return source_fingerprint(tuple(_path(m) for m in sources(module)))


def update() -> list[str]:
    """Rewrite every stale ``COMPILED_AGAINST`` until none is (a module's own value is part of
    the sources of the modules that import it); returns the modules changed."""
    changed: list[str] = []
    stale = True
    while stale:
        stale = False
        for module in compiled_modules():
            path = _path(module)
            text = path.read_text(encoding="utf-8")
            new = _MARK.sub(f'COMPILED_AGAINST = "{expected(module)}"', text, count=1)
            if new != text:
                path.write_text(new, encoding="utf-8")
                stale = True
                if module not in changed:
                    changed.append(module)
    return changed


if __name__ == "__main__":
    print("updated:", ", ".join(update()) or "nothing (all current)")
