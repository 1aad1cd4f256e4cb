"""pytest's start-up hook for the whole repository (doctests of oddbands/ and tests/).

The suite runs in 2 pytest-xdist workers on 2 cores; a multi-threaded OpenBLAS in each worker
oversubscribes them (spinning threads), so BLAS is single-threaded unless the caller set it.
numba's own threads are left alone: tests of the parallel kernels need them.
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
