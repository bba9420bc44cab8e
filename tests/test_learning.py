"""SAC really learns: Pendulum-v1 with the default hyperparameters, one seed, 10k environment steps."""
from softac.sac import SACConfig
from softac.train import train


def test_sac_reaches_minus_300_on_pendulum_within_10k_steps():
    result = train("Pendulum-v1", steps=10_000, seed=0, out=None, config=SACConfig(), eval_every=10_000,
                   eval_episodes=10, progress=False)
    final = result["eval"][-1]["return_mean"]
    assert final >= -300, f"mean deterministic return after 10k steps: {final:.1f}"
