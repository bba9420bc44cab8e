"""Chapter 9 exercises, solved. Grade with:  softac grade ch09 --target solutions"""
import torch

from softac.sac import polyak_update


def mystery_run() -> str:
    """The run plan's experiment `ch09-mystery` (book/results/ch09_mystery/Pendulum-v1_seed3.csv) is SAC on
    Pendulum-v1 with one of the gallery's bugs planted, on a seed the gallery did not use. Its dashboard is plotted
    beside the healthy runs' in the chapter's section "Exercises". Which bug is it?"""
    return "log-pi-in-env-units"


# Fix the colleague's update. A colleague copied SAC.update to add a feature, and their Pendulum run stopped
# learning. The function below is their copy: it runs, its shapes are right, and two of its lines are wrong, each a
# bug of the gallery or a close cousin of one. Find both, fix them, then set FIXED = True so that the grader checks
# your update against SAC.update (one step from the same weights and noise, with target critics that differ from
# the online ones).
FIXED = True


def update(agent, batch) -> dict:
    """One SAC gradient step on a softac SAC agent: critic targets, critic step, actor step, temperature step,
    Polyak averaging (the algorithm box of chapter 4)."""
    alpha = agent.log_alpha.exp().detach()  # was log_alpha itself: alpha = 0 at the start, and negative later

    target = agent.soft_q_target(batch, alpha)
    critic_loss, q = agent.critic_loss(batch, target)
    agent.critic_optimizer.zero_grad(set_to_none=True)
    critic_loss.backward()
    agent.critic_optimizer.step()

    policy_loss, log_pi = agent.policy_loss(batch.obs, alpha)
    actor_params = list(agent.actor.parameters())
    for p, g in zip(actor_params, torch.autograd.grad(policy_loss, actor_params)):
        p.grad = g
    agent.actor_optimizer.step()

    temperature_loss = agent.temperature_loss(log_pi)
    if agent.config.learn_temperature:
        agent.alpha_optimizer.zero_grad(set_to_none=True)
        temperature_loss.backward()
        agent.alpha_optimizer.step()

    polyak_update(agent.critic_target, agent.critic, agent.config.tau)  # was swapped: the online critic pulled back
    return {"critic_loss": critic_loss.detach(), "alpha": alpha}


def saturated_share(mean, log_std, noise, threshold=0.99) -> float:
    """The dashboard's `saturated` column: the share of the coordinates of the sampled normalised actions
    y = tanh(mean + exp(log_std) * noise) with |y| > threshold.  mean, log_std, noise: (B, A) -> a float in [0, 1]."""
    y = torch.tanh(mean + log_std.exp() * noise)
    return float((y.abs() > threshold).float().mean())
