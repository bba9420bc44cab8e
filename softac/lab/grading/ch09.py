"""Checks for exercises/ch09_debugging.py: the mystery run's bug against the committed answer (each wrong bug named
with what its dashboard would have shown), the colleague's update against SAC.update on one step from the same
weights and noise, and the saturated share against a count done here."""
import copy

import numpy as np
import torch

from softac.buffer import Batch
from softac.lab.grading import Mismatch, NotAttempted, exercise, expect_close
from softac.sac import SAC, SACConfig

MYSTERY = "log-pi-in-env-units"
# the mystery's mechanical signature, which a wrong answer's reason names: on Pendulum's box [-2, 2], log pi in the
# environment's units is log 2 below the normalised one, whatever the seed
_GAP = ("in the mystery run the learner's entropy sits a constant log 2 = 0.69 nats above the measured one (the lag "
        "taken out), which only a bug in the learner's log pi can do")
# each other answer, with the reading of the mystery's dashboard that rules it out (chapter 9's symptom table)
NOT_THE_MYSTERY = {
    "healthy": "a healthy learner's entropy agrees with the measured one, the lag taken out; " + _GAP,
    "stale-next-action": "an old policy's next action pulls the critic below the soft return, and leaves log pi "
                         "alone; " + _GAP,
    "truncation-as-termination": "cutting the bootstrap at the time limit changes the critic's targets, not log pi; "
                                 + _GAP,
    "no-termination-mask": "Pendulum never terminates: without the mask its run is the healthy one bit for bit",
    "no-tanh-correction": "without the tanh correction the log-std runs to its clamp, the learner's entropy towards "
                          "3.42 and the measured one far lower: the gap would be tens of nats, not log 2; the "
                          "mystery's stays at log 2 = 0.69",
    "alpha-without-exp": ("log alpha read as alpha makes the updates use another temperature than the agent "
                          "reports, starting near 0; the mystery's two agree, and start near 1"),
    "frozen-target": "a frozen target leaves the critic near one step's reward, far above the soft return, and "
                     "leaves log pi alone; " + _GAP,
    "mean-of-twins": "the mean of the twins makes the critic overestimate, and leaves log pi alone; " + _GAP
                     + " (a log pi bug lifts the critic above the soft return too: read the entropy gap first)",
    "reward-scale-100": "the critic and the TD error would be on a scale a hundred times the healthy one's, and log "
                        "pi is left alone; " + _GAP,
    "target-entropy-sign": "the target entropy would read +1, and the temperature would climb at every "
                           "evaluation; the mystery's target reads -1",
}


@exercise("ch09", "mystery_run")
def check_mystery(mod):
    from softac.lab.bugs import BUGS

    got = mod.mystery_run()
    if got == MYSTERY:
        return
    if got in NOT_THE_MYSTERY:
        raise Mismatch(f"not {got!r}: {NOT_THE_MYSTERY[got]}", "another bug of the gallery", got)
    raise Mismatch("the name of one of the gallery's bugs", f"one of {', '.join(BUGS)}", got)


def _agent_with_moved_targets(seed: int, learn_temperature: bool = True) -> SAC:
    """A small SAC on Pendulum's box [-2, 2], alpha 0.3, target critics that are not copies of the online ones."""
    agent = SAC(3, np.array([-2.0]), np.array([2.0]),
                SACConfig(hidden=(16, 16), batch_size=8, buffer_size=100, init_alpha=0.3, fused_update=False,
                          learn_temperature=learn_temperature),
                seed=seed)
    g = torch.Generator().manual_seed(seed + 1)
    with torch.no_grad():
        for p in agent.critic_target.parameters():
            p.add_(0.1 * torch.randn(p.shape, generator=g))
    return agent


def _batch(seed: int) -> Batch:
    g = torch.Generator().manual_seed(seed)
    b = 8
    return Batch(torch.randn(b, 3, generator=g), (torch.rand(b, 1, generator=g) * 2 - 1) * 2, torch.randn(b, generator=g),
                 torch.randn(b, 3, generator=g), torch.tensor([0, 1, 0, 0, 1, 0, 1, 0.0]),
                 torch.tensor([0, 0, 1, 1, 0, 0, 1, 1.0]))


@exercise("ch09", "fix_the_update")
def check_update(mod):
    if not getattr(mod, "FIXED", False):
        raise NotAttempted("set FIXED = True once you have fixed the colleague's update")
    for learn_temperature in (True, False):  # False: a fixed temperature (chapter 6) must not take a step
        reference = _agent_with_moved_targets(seed=3, learn_temperature=learn_temperature)
        yours = copy.deepcopy(reference)
        batch = _batch(5)
        torch.manual_seed(7)
        expected = SAC.update(reference, batch)
        torch.manual_seed(7)
        got = mod.update(yours, batch)
        setting = "" if learn_temperature else " (learn_temperature=False)"
        expect_close(f"alpha, the temperature the step used (exp of log alpha){setting}", got["alpha"],
                     expected["alpha"], atol=1e-6)
        expect_close(f"log alpha after the temperature step{setting}", yours.log_alpha.detach(),
                     reference.log_alpha.detach(), atol=1e-6)
        for part in ("critic_target", "critic", "actor"):
            for (name, p), q in zip(getattr(yours, part).named_parameters(), getattr(reference, part).parameters()):
                # one Adam step moves each weight by about the learning rate: a gradient that differs anywhere shows
                expect_close(f"{part}.{name} after one step (Polyak: target <- (1 - tau) target + tau online)"
                             f"{setting}", p.detach(), q.detach(), atol=1e-6, rtol=1e-5)


@exercise("ch09", "saturated_share")
def check_saturated(mod):
    # u = mean + sigma eps by coordinate: 3.5, 1.2 | 0, 3 | -3.65, 0.7 | 0, 0. At 0.99, |tanh u| is above it for
    # 3.5, 3 and -3.65 (3 of 8), where |u| > 0.99 holds for 4, the means alone for 1, and 3 of the 4 states have one
    mean = torch.tensor([[2.0, 0.0], [0.0, 3.0], [-2.0, 0.5], [0.0, 0.0]])
    log_std = torch.tensor([[0.0, 0.0], [0.0, -5.0], [0.5, 0.0], [-30.0, -30.0]])
    noise = torch.tensor([[1.5, 1.2], [0.0, 0.0], [-1.0, 0.2], [0.0, 0.0]])
    u = mean.double() + log_std.double().exp() * noise.double()
    for threshold in (0.99, 0.8):  # at 0.8, tanh(1.2) = 0.83 counts too: 4 of 8
        expected = float((torch.tanh(u).abs() > threshold).double().mean())
        got = mod.saturated_share(mean, log_std, noise, threshold)
        expect_close(f"the share of the 8 coordinates with |tanh(u)| > {threshold}, u = mean + exp(log_std) noise",
                     float(got), expected, atol=1e-9)
