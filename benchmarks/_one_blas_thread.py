"""Imported first by every benchmark: one BLAS/OpenMP thread per process.

numpy's BLAS would otherwise start a thread per core inside small matrix products (one
core benchmark moved from 21 ms to 3.5 s with OpenBLAS threads inside ``expm``), and two
Dask workers on two cores would fight over four. It must run before numpy is imported.
"""

import os

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
for _var in THREAD_VARIABLES:
    os.environ[_var] = "1"
