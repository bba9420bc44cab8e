"""Every test and every chapter notebook runs in quick mode (tiny budgets, seconds each)."""
import os

os.environ.setdefault("SOFTAC_QUICK", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
