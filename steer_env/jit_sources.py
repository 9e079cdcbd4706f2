"""Which compiled modules build in which others' code, so that numba's cache cannot serve a
stale build.

numba's ``cache=True`` keys a compiled function by its own source file only: an edit to a
function it inlines from another module (``kernel_math.atan`` into ``kernel.run_row``) leaves
the old machine code in the cache. Each module below writes down ``COMPILED_AGAINST``, the
fingerprint of the sources it compiles in; a test fails until that value is updated, and the
edit that updates it is what makes numba recompile the module.
"""

from __future__ import annotations

import hashlib
import importlib.util

# module -> the modules whose numba functions it compiles in
JIT_DEPENDENCIES: dict[str, tuple[str, ...]] = {
    "steer_env.kernel_contact": ("steer_env.kernel_math",),
    "steer_env.kernel_vehicle": ("steer_env.kernel_layout", "steer_env.kernel_math"),
    "steer_env.kernel": ("steer_env.kernel_contact", "steer_env.kernel_layout",
                         "steer_env.kernel_math", "steer_env.kernel_vehicle"),
    "steer_env.kernel_lanes_contact": ("steer_env.kernel_contact", "steer_env.kernel_layout",
                                       "steer_env.kernel_math"),
    "steer_env.kernel_lanes": ("steer_env.kernel", "steer_env.kernel_contact",
                               "steer_env.kernel_lanes_contact", "steer_env.kernel_layout",
                               "steer_env.kernel_math", "steer_env.kernel_vehicle"),
    "steer_env.envs.step": ("steer_env.kernel", "steer_env.kernel_contact",
                            "steer_env.kernel_lanes", "steer_env.kernel_lanes_contact",
                            "steer_env.kernel_layout", "steer_env.kernel_math",
                            "steer_env.kernel_vehicle"),
}


def source_fingerprint(modules: tuple[str, ...]) -> str:
    """A short hash of the source files of ``modules`` (found without importing them)."""
    h = hashlib.sha1()
    for name in modules:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            raise ImportError(f"no source for module {name!r}")
        with open(spec.origin, "rb") as f:
            h.update(name.encode() + b"\0" + f.read())
    return h.hexdigest()[:12]


def expected(module: str) -> str:
    """The ``COMPILED_AGAINST`` value ``module`` should hold now."""
    return source_fingerprint(JIT_DEPENDENCIES[module])


def update() -> list[str]:
    """Rewrite every stale ``COMPILED_AGAINST`` in the table's order (a module's own value is
    part of the sources of the modules after it); returns the modules changed."""
    import re

    changed = []
    for module in JIT_DEPENDENCIES:
        spec = importlib.util.find_spec(module)
        assert spec is not None and spec.origin is not None
        with open(spec.origin, encoding="utf-8") as f:
            text = f.read()
        new = re.sub(r'^COMPILED_AGAINST = "[^"]*"$', f'COMPILED_AGAINST = "{expected(module)}"',
                     text, count=1, flags=re.M)
        if new != text:
            with open(spec.origin, "w", encoding="utf-8") as f:
                f.write(new)
            changed.append(module)
    return changed


if __name__ == "__main__":
    print("updated:", ", ".join(update()) or "nothing (all current)")
