"""Background work: Celery tasks (``workers.tasks``) over pure functions (``workers.geometry``)."""

import os

# numba's OpenMP layer (libgomp) spin-waits between parallel regions by default; SIFT flow
# opens hundreds of short ones a pair, so with the other core busy two threads took 1.9x the
# time of one (bench/bench_siftflow_threads.py), sleeping threads 1.07x. libgomp reads this
# when it loads, at numba's first parallel call, which always comes after this import.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
