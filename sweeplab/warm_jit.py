"""Compile the numba kernels once: ``python -m sweeplab.warm_jit`` (``make install`` runs it).

The hot paths of both programs are compiled with ``@njit(cache=True)`` (sim_vehicle/physics/fused.py, the
service's filters, laws and mixer). A process that finds no cache compiles what it calls — about 10-25 s
for the whole loop on this machine's 2 shared cores — and writes the cache beside the sources
(``__pycache__``; NUMBA_CACHE_DIR elsewhere). This flies one short in-process flight (pitch_inertia, 21 s of
vehicle time) so every kernel the identification flight calls is compiled and cached before the first test
or sweep; later processes only load it (docs/architecture.md, "Compiled hot paths").
"""
from __future__ import annotations

import time

from sweeplab.inproc import fly_inprocess
from sweeplab.setup import build_setup

WARM_FLIGHT = {"experiment": "pitch_inertia", "seed": 0, "duration_s": 21.0}


def main() -> None:
    t0 = time.perf_counter()
    r = fly_inprocess(build_setup(WARM_FLIGHT))
    print(f"warm_jit: {r.status}, numba kernels compiled or loaded in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
