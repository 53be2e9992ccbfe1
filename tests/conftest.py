"""Test configuration: single-threaded BLAS (the models' dense matrices are small; threads only
contend on 2 cores) and a non-interactive matplotlib backend, before numpy or pyplot load."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
