"""softac: the reference implementation behind the Soft Actor-Critic textbook.

One module per idea of the book:

- ``softac.maxent``        chapter 1, the maximum-entropy objective in the one-step case
- ``softac.tabular``       chapter 2, soft policy iteration on finite MDPs
- ``softac.temperature``   chapter 3, the temperature as a dual variable
- ``softac.distributions`` ``softac.networks`` ``softac.buffer`` ``softac.sac`` ``softac.train``
                           chapter 4, continuous SAC
"""
import os

__version__ = "0.1.0"


def quick_mode() -> bool:
    """True when ``SOFTAC_QUICK=1``: chapters and benchmarks shrink their budgets to seconds."""
    return os.environ.get("SOFTAC_QUICK", "0") not in ("", "0", "false", "False")


# softac's own environment ids (softac/Biped-v0, chapter 7's variants) are registered with Gymnasium on import, so
# that ``import softac`` is enough for ``gymnasium.make("softac/Biped-v0")`` (Gymnasium itself, not torch: ~0.3 s)
from softac import envs as _envs  # noqa: E402,F401
