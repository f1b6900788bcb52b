"""One ReservoirPy RLS update at 400 features, 1 output: the baseline of benches/online.rs.

Run in the same session as the Rust bench, one BLAS thread (the Rust update is
single-threaded), from a virtual environment with ReservoirPy:

    python3 -m venv target/venv-rpy && target/venv-rpy/bin/pip install reservoirpy  # once
    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 target/venv-rpy/bin/python scripts/rls_reservoirpy.py

Prints the median over repeats of (a) one update inside `partial_fit` over a long
sequence (the per-step cost of ReservoirPy's learning loop, call overhead amortized) and
(b) one `partial_fit` call per step (what a step-by-step online loop pays), in µs.
"""

import json
import statistics
import time

import numpy as np
import reservoirpy
from reservoirpy.nodes import RLS

N, STEPS, REPEATS = 400, 2_000, 7
rng = np.random.default_rng(1)
x = rng.uniform(-1.0, 1.0, size=(STEPS, N))
y = rng.uniform(-1.0, 1.0, size=(STEPS, 1))

node = RLS(alpha=1e-4, forgetting=0.999)
node.partial_fit(x[:10], y[:10])  # initialize

amortized = []
for _ in range(REPEATS):
    start = time.perf_counter()
    node.partial_fit(x, y)
    amortized.append((time.perf_counter() - start) / STEPS * 1e6)

per_call = []
for _ in range(REPEATS):
    start = time.perf_counter()
    for t in range(STEPS // 4):
        node.partial_fit(x[t : t + 1], y[t : t + 1])
    per_call.append((time.perf_counter() - start) / (STEPS // 4) * 1e6)

print(
    json.dumps(
        {
            "reservoirpy": reservoirpy.__version__,
            "numpy": np.__version__,
            "features": N,
            "rls_update_in_partial_fit_us": statistics.median(amortized),
            "rls_partial_fit_per_step_us": statistics.median(per_call),
        }
    )
)
