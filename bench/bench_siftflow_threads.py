"""SIFT flow with one and two threads while the machine's other core is busy, per threading
setup, side by side in one run (issue 17: "with 2 threads on a machine whose other core is
busy, never slower than 1 thread").

numba's OpenMP layer (libgomp) spin-waits between parallel regions; SIFT flow opens hundreds
of short ones per pair (one per belief-propagation sweep and level), so when another process
holds the second core, the spinning thread steals the time the working one needs. Each setup
runs in a fresh process (the layer and its wait policy are fixed at the first parallel call):

- ``omp`` with libgomp's default wait (spin a while, then sleep): the old behaviour;
- ``omp`` with ``OMP_WAIT_POLICY=ACTIVE`` (spin only);
- ``omp`` with ``OMP_WAIT_POLICY=PASSIVE``: threads sleep at once between regions;
- ``omp`` with ``GOMP_SPINCOUNT=10000``: a short spin, then sleep;
- ``workqueue``: numba's own layer (no spinning, simpler scheduling);
- ``default``: what the service now runs (``workers/__init__.py`` sets the passive policy).

    python bench/bench_siftflow_threads.py [--size 256] [--repeat 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]

SETUPS: dict[str, dict[str, str]] = {
    # an empty value keeps workers/__init__.py from setting PASSIVE, and libgomp ignores it
    "omp, libgomp's default wait (the old default)": {
        "NUMBA_THREADING_LAYER": "omp",
        "OMP_WAIT_POLICY": "",
    },
    "omp, active wait": {"NUMBA_THREADING_LAYER": "omp", "OMP_WAIT_POLICY": "ACTIVE"},
    "omp, passive wait": {"NUMBA_THREADING_LAYER": "omp", "OMP_WAIT_POLICY": "PASSIVE"},
    "omp, spin 10k then sleep": {"NUMBA_THREADING_LAYER": "omp", "GOMP_SPINCOUNT": "10000"},
    "workqueue": {"NUMBA_THREADING_LAYER": "workqueue"},
    "default (as the service runs)": {},
}


def _spin(stop: float) -> None:  # the busy other core
    x = 0
    while time.time() < stop:
        x += 1


def _child(size: int, repeat: int) -> None:
    """Time one pair with 1 and 2 threads in this process; print JSON."""
    import numba
    import numpy as np
    from scipy.ndimage import gaussian_filter

    from workers.geometry.siftflow import sift_flow

    rng = np.random.default_rng(0)
    big = gaussian_filter(rng.standard_normal((size + 32, size + 32)), 2.0)
    big = np.round(20 + 200 * (big - big.min()) / np.ptp(big)).astype(np.uint8)
    a, b = big[16 : 16 + size, 16 : 16 + size], big[13 : 13 + size, 18 : 18 + size]
    sift_flow(a[:64, :64], b[:64, :64])  # compile, and start the threading layer
    out: dict[str, object] = {"layer": numba.threading_layer()}
    for threads in (1, 2):
        numba.set_num_threads(threads)
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            sift_flow(a, b)
            times.append(time.perf_counter() - start)
        out[f"threads_{threads}"] = times
    print(json.dumps(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--idle", action="store_true", help="also run with the other core idle")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.size, args.repeat)
        return
    record: dict[str, object] = {"size": args.size, "cpus": os.cpu_count(), "setups": {}}
    print("| setup | other core | layer | 1 thread (s) | 2 threads (s) | 2 / 1 |")
    print("|---|---|---|---|---|---|")
    runs = [(name, env, True) for name, env in SETUPS.items()]
    if args.idle:
        runs += [(name, env, False) for name, env in SETUPS.items()]
    for name, env, busy in runs:
        child_env = {
            k: v
            for k, v in os.environ.items()
            if k not in ("NUMBA_THREADING_LAYER", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT")
        }
        child_env.update(env, PYTHONPATH=str(REPO_ROOT))
        hog = multiprocessing.Process(target=_spin, args=(time.time() + 600,), daemon=True)
        if busy:
            hog.start()
        try:
            done = subprocess.run(
                [sys.executable, __file__, "--child", "--size", str(args.size),
                 "--repeat", str(args.repeat)],
                env=child_env, check=True, capture_output=True, text=True,
            )  # fmt: skip
        finally:
            if busy:
                hog.terminate()
                hog.join()
        result = json.loads(done.stdout.strip().splitlines()[-1])
        one, two = (statistics.median(result[f"threads_{n}"]) for n in (1, 2))
        result["ratio_2_over_1"] = two / one
        result["other_core"] = "busy" if busy else "idle"
        record["setups"][f"{name}, other core {result['other_core']}"] = result  # type: ignore[index]
        print(
            f"| {name} | {result['other_core']} | {result['layer']} | {one:.3f} | {two:.3f} "
            f"| {two / one:.2f} |"
        )
    if args.json:
        args.json.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
