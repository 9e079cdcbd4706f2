"""The physics: the steering system (eq. 13-15), the vehicle models, the boundary distance and
the Jw criterion, as one batched numba kernel, and the arrays it runs on.

``import steer_env.physics`` imports no numba; the compiled modules load when a batch first runs.
Modules, each importing only those before it: ``layout`` (the arrays' columns, failure codes,
shared constants), ``maths`` (atan, sin, cos in the two forms the kernel needs), ``contact``
(the body's distance to the bounds), ``vehicle`` (the tyre and axle forces), ``kernel`` (the
row kernel: integration and criterion), ``lanes_contact`` and ``lanes`` (the same arithmetic
across rows in SIMD lanes), ``projections`` (luz and tar in numpy), ``jit_sources`` (the
compiled modules' fingerprints). Nothing here imports the rest of ``steer_env``: the parameter
dataclasses and tracks sit above it, and ``steer_env.batch`` (``KernelBatch``), the one place
where Python meets the kernel, above them.
"""
