"""Every test and every chapter notebook runs in quick mode (tiny budgets, seconds each)."""
import os

os.environ.setdefault("SOFTAC_QUICK", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
# Under `pytest -n 2` two workers share 2 cores: one thread each, since OpenMP threads contending for the
# same cores slow torch down many times over.
if "PYTEST_XDIST_WORKER" in os.environ:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
