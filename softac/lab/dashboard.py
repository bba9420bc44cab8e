"""Chapter 9: a dashboard of what a SAC run is doing, logged at every evaluation, cheap enough to leave on.

    trainer = Trainer("Pendulum-v1", config=SACConfig())
    dashboard = Dashboard(trainer)          # counts the updates from here on
    ... train ...
    row = dashboard(step, eval_env)         # the columns below, for this evaluation window

The columns (``COLUMNS``), each a window's reading:

* ``alpha_used``: the temperature the updates of the window used (their mean), ``target_entropy`` the learner's
  target, ``entropy`` the policy's entropy measured in normalised units (chapter 4), ``entropy_learner`` the entropy
  as the learner's own updates computed it (their mean). A healthy run has the last two equal up to the window's
  lag: ``entropy_learner`` averages the window, ``entropy`` is read at its end, so while the entropy falls the first
  sits above the second (chapter 9 compares it with the mean of the measured entropy at the window's two ends).
* ``q_estimate``, ``soft_mc_return``, ``mc_return``, ``bias``, ``mc_states``: the online critic against the discounted
  soft Monte-Carlo return of the same states and actions, chapter 6's measurement (``softac.lab.diagnostics``) on
  ``episodes`` sampled episodes, at the temperature the learner used. The episodes run past the task's time limit by
  the tail horizon H (459 steps at gamma = 0.99), so that every state before the limit has its return to within 1%:
  chapter 6's rule would count no state of a Pendulum episode, whose 200-step limit is shorter than H. The critic
  has no horizon (training bootstraps at the limit), so its value is the same question at every such state.
* ``td_error``: the mean |Q_j(s, a) - y| over a probe batch and the critics, y the learner's own target: how well the
  critics fit what they are trained on. ``grad_critic``, ``grad_actor``, ``grad_temperature``: the gradient norms of the
  learner's three losses on that batch.
* ``saturated``: the share of sampled action coordinates with |tanh(u)| > 0.99, at the box's edge;
  ``log_std_mean`` and ``log_std_at_bound``: the actor's log-std on the probe states, and the share of coordinates the
  clamp [LOG_STD_MIN, LOG_STD_MAX] holds.
* ``replay_ratio``: the gradient steps the window took per environment step.

Two rules make the readings trustworthy. **The dashboard measures with the book's equations, not the learner's own
code** (entropy, saturation and the soft return come from the actor's outputs through ``squashed_sample``): a learner
with a bug in its log-probability would otherwise measure itself with the same bug. Where the reading *is* the
learner's (its own entropy, its losses' gradients, its TD error), the column says so. **The dashboard does not touch
the training**: the probe batch is drawn with a generator of its own, every sample inside ``isolated_torch_rng``, the
episodes in copies of the evaluation's task of its own, and the gradients by ``torch.autograd.grad`` (no ``.grad``, no
optimiser), so a run trains the same, bit for bit, with it or without it (tests/test_dashboard.py).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import torch

from softac.distributions import LOG_STD_MAX, LOG_STD_MIN, squashed_sample
from softac.lab import diagnostics

COLUMNS = ("alpha_used", "target_entropy", "entropy", "entropy_learner", "q_estimate", "soft_mc_return", "mc_return",
           "bias", "mc_states", "td_error", "grad_critic", "grad_actor", "grad_temperature", "saturated",
           "log_std_mean", "log_std_at_bound", "replay_ratio")
PROBE_BATCH = 256  # states of the probe batch, each sampled SAMPLES_PER_STATE times for the entropy and saturation
SAMPLES_PER_STATE = 4
EPISODES = 5  # episodes of the soft Monte-Carlo return (chapter 6's runs use 10: half the cost, a noisier reading)
SATURATION = 0.99  # |tanh(u)| above this: tanh's slope 1 - y^2 is below 0.02, and the action sits at its bound
# seed offsets of the dashboard's own draws, past any step count and every other diagnostic's (softac.lab.runs)
PROBE_SEED, EPISODE_SEED = 5_000_000, 6_000_000
WINDOW_STATS = ("alpha", "entropy")  # what the update reports that the window averages


class CountedUpdate:
    """A trainer's update, counted: how many ran since the last reading, and the sums of their statistics (tensor
    additions, no host sync). It calls ``inner`` and returns what it returns, nothing else."""

    def __init__(self, inner):
        self.inner = inner
        self.reset()

    def reset(self):
        self.calls, self.sums = 0, {}

    def __call__(self, batch):
        stats = self.inner(batch)
        self.calls += 1
        for key in WINDOW_STATS:
            if key in stats:
                self.sums[key] = stats[key] + self.sums[key] if key in self.sums else stats[key].detach().clone()
        return stats

    def means(self) -> dict[str, float]:
        return {key: float(total) / self.calls for key, total in self.sums.items()} if self.calls else {}


class _BookPolicy:
    """The agent as the book's equations read it, for chapter 6's rollouts: its actor through the right tanh-Gaussian
    (``squashed_sample``), whatever a planted bug did to the agent's own ``policy``."""

    def __init__(self, agent):
        self.agent, self.device, self.log_alpha = agent, agent.device, agent.log_alpha  # log_alpha: marks it soft

    def policy(self, obs, deterministic: bool = False, noise=None):
        mean, log_std = self.agent.actor(obs)
        return squashed_sample(mean, log_std, self.agent.scale, self.agent.center, deterministic, noise)


class Dashboard:
    """Attach to a softac Trainer (wraps its ``update`` to count it); call at each evaluation for the window's row.

    ``seed``: the dashboard's own draws are seeded seed + offset + step (default: the trainer's seed). ``episodes``:
    the soft Monte-Carlo return's. Attach *after* planting a bug that replaces the update (``softac.lab.bugs``)."""

    def __init__(self, trainer, seed: int | None = None, episodes: int = EPISODES, probe_batch: int = PROBE_BATCH):
        if not hasattr(trainer, "buffer") or not hasattr(trainer.agent, "soft_q_target"):
            raise TypeError(f"the dashboard reads a softac Trainer of SAC, not a {type(trainer).__name__} of "
                            f"{type(getattr(trainer, 'agent', None)).__name__}")
        if episodes < 1 or probe_batch < 1:
            raise ValueError(f"episodes and probe_batch must be >= 1, got {episodes} and {probe_batch}")
        self.trainer, self.episodes, self.probe_batch = trainer, episodes, probe_batch
        self.long_envs = {}  # env id -> ``episodes`` copies of the task, its time limit extended by the tail horizon
        self.seed = trainer.seed if seed is None else seed
        self.counted = trainer.update if isinstance(trainer.update, CountedUpdate) else CountedUpdate(trainer.update)
        trainer.update = self.counted
        self.window_start = trainer.step_count

    def __call__(self, step: int, env) -> dict[str, float]:
        """The row of the window that ends at ``step`` (then a new window starts): every column of ``COLUMNS``,
        nan where there is nothing to read yet (no update in the window: no learner's statistics)."""
        trainer, agent = self.trainer, self.trainer.agent
        row = dict.fromkeys(COLUMNS, math.nan)
        env_steps, means = trainer.step_count - self.window_start, self.counted.means()
        row["replay_ratio"] = self.counted.calls / env_steps if env_steps else math.nan
        row["target_entropy"] = float(agent.target_entropy)
        alpha = means.get("alpha", agent.alpha)  # before any update: the temperature it starts with
        row["alpha_used"], row["entropy_learner"] = means.get("alpha", math.nan), means.get("entropy", math.nan)
        row |= self.soft_return_columns(step, env, alpha)
        if len(trainer.buffer) > 0:
            row |= self.probe_columns(step, alpha)
        self.counted.reset()
        self.window_start = trainer.step_count
        return {key: round(float(value), 5) for key, value in row.items()}

    def soft_return_columns(self, step: int, env, alpha: float) -> dict[str, float]:
        """Chapter 6's critic against the soft Monte-Carlo return, on the book's policy, at the learner's alpha."""
        agent = self.trainer.agent
        envs, time_limit = self.long_envs_like(env)
        recorded = rollout_together(_BookPolicy(agent), envs, seed=self.seed + EPISODE_SEED + step)
        with torch.inference_mode():
            q_values = [agent.critic(torch.as_tensor(e.obs, device=agent.device),
                                     torch.as_tensor(e.actions, device=agent.device)).cpu().numpy() for e in recorded]
        measured = diagnostics.overestimation_from(recorded, q_values, agent.config.gamma, alpha,
                                                   time_limit=time_limit)
        return measured.columns()

    def long_envs_like(self, env) -> tuple[list, int | None]:
        """(envs, limit): ``episodes`` copies of ``env``'s task with its time limit extended by the tail horizon, and
        that longer limit; where the task has no time limit (or gamma = 1) copies as it is, and its own limit (then
        chapter 6's rule counts what it can)."""
        from softac.envs import make_env

        spec = env.spec
        if spec is None:
            raise ValueError("the dashboard makes its own copies of the evaluation's task, which needs a registered id")
        limit, horizon = spec.max_episode_steps, diagnostics.tail_horizon(self.trainer.agent.config.gamma)
        longer = limit is not None and not math.isinf(horizon)
        if spec.id not in self.long_envs:
            kwargs = {**spec.kwargs, **({"max_episode_steps": limit + horizon} if longer else {})}
            self.long_envs[spec.id] = [make_env(spec.id, **kwargs) for _ in range(self.episodes)]
        return self.long_envs[spec.id], (limit + horizon if longer else limit)

    def probe_batch_of(self, step: int):
        """The probe batch: rows of the replay buffer drawn with the dashboard's own generator."""
        buffer = self.trainer.buffer
        generator = torch.Generator(device=buffer.storage.device).manual_seed(self.seed + PROBE_SEED + step)
        index = torch.randint(0, len(buffer), (self.probe_batch,), generator=generator, device=buffer.storage.device)
        return buffer.split(buffer.storage[index])

    def probe_columns(self, step: int, alpha: float) -> dict[str, float]:
        """TD error and gradient norms of the learner's own losses, and the book's entropy, saturation and log-std,
        on the probe batch."""
        agent = self.trainer.agent
        batch = self.probe_batch_of(step)
        alpha_t = torch.tensor(alpha, dtype=torch.float32, device=agent.device)
        with diagnostics.isolated_torch_rng(self.seed + PROBE_SEED + step, agent.device):
            target = agent.soft_q_target(batch, alpha_t)  # the learner's own pieces (planted bugs included)
            critic_loss, q = agent.critic_loss(batch, target)
            critic_grads = torch.autograd.grad(critic_loss, list(agent.critic.parameters()))
            policy_loss, log_pi = agent.policy_loss(batch.obs, alpha_t)
            actor_grads = torch.autograd.grad(policy_loss, list(agent.actor.parameters()))
            (temperature_grad,) = torch.autograd.grad(agent.temperature_loss(log_pi), [agent.log_alpha])
            with torch.no_grad():  # the book's measures, from the actor's outputs
                obs = batch.obs.repeat(SAMPLES_PER_STATE, 1)
                mean, raw_log_std = agent.actor.net(obs).chunk(2, dim=-1)
                log_std = raw_log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
                ones = torch.ones(agent.act_dim, device=agent.device)
                y, book_log_pi = squashed_sample(mean, log_std, ones, torch.zeros_like(ones))  # y = tanh(u)
        held = (raw_log_std >= LOG_STD_MAX) | (raw_log_std <= LOG_STD_MIN)
        return {"td_error": float((q.detach() - target).abs().mean()), "grad_critic": _norm(critic_grads),
                "grad_actor": _norm(actor_grads), "grad_temperature": float(temperature_grad.abs()),
                "entropy": float(-book_log_pi.mean()), "saturated": float((y.abs() > SATURATION).float().mean()),
                "log_std_mean": float(log_std.mean()), "log_std_at_bound": float(held.float().mean())}


def rollout_together(agent, envs: list, seed: int) -> list[diagnostics.Episode]:
    """One sampled episode in each of ``envs`` (env i reset with seed + i), stepped together so that one batched
    forward of the policy serves them all (chapter 6's ``diagnostics.rollout`` steps one at a time: about 5x the
    cost at 5 episodes); the noise from torch's generator seeded with ``seed``, isolated."""
    records = [{"obs": [], "actions": [], "rewards": [], "log_pi": []} for _ in envs]
    obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(envs)]
    ended = [None] * len(envs)  # (terminated, truncated) once done
    with diagnostics.isolated_torch_rng(seed, agent.device), torch.inference_mode():
        while any(end is None for end in ended):
            active = [i for i, end in enumerate(ended) if end is None]
            batch = torch.as_tensor(np.stack([obs[i] for i in active]).astype(np.float32), device=agent.device)
            actions, log_pis = agent.policy(batch)
            actions, log_pis = actions.cpu().numpy(), log_pis.cpu().numpy()
            for k, i in enumerate(active):
                record = records[i]
                record["obs"].append(np.asarray(obs[i], dtype=np.float32))
                record["actions"].append(actions[k])
                record["log_pi"].append(float(log_pis[k]))
                obs[i], reward, terminated, truncated, _ = envs[i].step(actions[k])
                record["rewards"].append(float(reward))
                if terminated or truncated:
                    ended[i] = (bool(terminated), bool(truncated))
    return [diagnostics.Episode(np.stack(r["obs"]), np.stack(r["actions"]), np.array(r["rewards"]),
                                np.array(r["log_pi"]), *end) for r, end in zip(records, ended)]


def _norm(grads) -> float:
    return float(torch.sqrt(sum(g.pow(2).sum() for g in grads)))


# ---------------------------------------------------------------------------------------------- the figure
# panel -> (title, [(column, line style, label)], y scale, or ("symlog", the range kept linear))
PANELS = {
    "return": ("return (deterministic evaluation)", [("return_mean", "-", None)], "linear"),
    "alpha": (r"temperature $\alpha$", [("alpha_used", "-", "the updates used"),
                                          ("alpha", "--", r"the agent's $e^{\log\alpha}$")], "symlog"),
    "entropy": ("entropy (normalised units)", [("entropy", "-", "measured"), ("entropy_learner", "--", "learner's"),
                                               ("target_entropy", ":", "target")], "linear"),
    "critic": ("critic Q and soft MC return", [("q_estimate", "-", "Q"), ("soft_mc_return", "--", "soft return")],
               ("symlog", 10.0)),
    "bias": (r"critic bias $Q - G^{\mathrm{soft}}$", [("bias", "-", None)], ("symlog", 10.0)),
    "td_error": (r"TD error $|Q - y|$", [("td_error", "-", None)], "log"),
    "gradients": ("gradient norms", [("grad_critic", "-", "critic"), ("grad_actor", "--", "actor")], "log"),
    "saturated": (r"share of actions with $|\tanh u| > 0.99$", [("saturated", "-", None)], "linear"),
    "log_std": ("share of log-std held by the clamp", [("log_std_at_bound", "-", None)], "linear"),
    "replay_ratio": ("updates per environment step", [("replay_ratio", "-", None)], "linear"),
}


def by_seed(rows: list[dict], column: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps (T,), values (seeds, T)) of ``column`` from rows with "step" and maybe "seed" (nan where a seed has
    no row or no such column)."""
    steps = np.array(sorted({int(r["step"]) for r in rows}))
    seeds = sorted({r.get("seed", 0) for r in rows})
    values = np.full((len(seeds), len(steps)), np.nan)
    where = {int(s): i for i, s in enumerate(steps)}
    for r in rows:
        if column in r and r[column] not in ("", None):
            values[seeds.index(r.get("seed", 0)), where[int(r["step"])]] = float(r[column])
    return steps, values


def plot_dashboard(runs: dict[str, list[dict]], panels=tuple(PANELS), reference: str | None = None, axes=None,
                   columns: int = 3, figure=None):
    """One figure of the dashboard: a panel per entry of ``panels`` (keys of ``PANELS``), each run of ``runs``
    (label -> evaluation rows, one or more seeds) as its median over seeds, the worst-to-best band under its first
    line; ``reference`` (a label of ``runs``) drawn in gray beneath the others. Draws on ``axes`` if given, else
    lays the panels out ``columns`` wide on ``figure`` (a matplotlib Figure, e.g. one made without pyplot) or on a
    new pyplot figure. Returns the figure."""
    import matplotlib.pyplot as plt

    unknown = [p for p in panels if p not in PANELS]
    if unknown:
        raise ValueError(f"unknown dashboard panels {unknown}; choose from {', '.join(PANELS)}")
    if axes is None:
        rows_of_panels = math.ceil(len(panels) / columns)
        size = (4.2 * columns, 2.9 * rows_of_panels)
        if figure is None:
            figure = plt.figure(figsize=size)
        else:
            figure.set_size_inches(*size)
        axes = figure.subplots(rows_of_panels, columns, squeeze=False).ravel()
        for ax in axes[len(panels):]:
            ax.set_visible(False)
    fig = axes[0].figure
    colours = iter(plt.rcParams["axes.prop_cycle"].by_key()["color"])
    order = ([reference] if reference in runs else []) + [label for label in runs if label != reference]
    for label in order:
        colour = "0.55" if label == reference else next(colours)
        for ax, panel in zip(axes, panels):
            title, lines, scale = PANELS[panel]
            for i, (column, style, line_label) in enumerate(lines):
                steps, values = by_seed(runs[label], column)
                if not np.isfinite(values).any():
                    continue
                with warnings.catch_warnings():  # a step no seed has read (e.g. during warm-up) is a gap, not a warning
                    warnings.simplefilter("ignore", RuntimeWarning)
                    median = np.nanmedian(values, axis=0) if len(values) > 1 else values[0]
                    low, high = np.nanmin(values, axis=0), np.nanmax(values, axis=0)
                name = label if line_label is None else f"{label}: {line_label}"
                ax.plot(steps, median, ls=style, color=colour, lw=1.6 if label != reference else 1.3, label=name)
                if i == 0 and len(values) > 1:
                    ax.fill_between(steps, low, high, color=colour, alpha=0.15, lw=0)
            ax.set_title(title, fontsize=9)
            scale, linthresh = _scale_and_linthresh(scale)
            ax.set_yscale(scale, **({"linthresh": linthresh} if scale == "symlog" else {}))
            ax.tick_params(labelsize=7)
            ax.set_xlabel("environment step", fontsize=8)
    for ax, panel in zip(axes, panels):
        _label_narrow_log_axis(ax, PANELS[panel][2])
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, framealpha=0.6)
    fig.tight_layout()
    return fig


def _scale_and_linthresh(scale) -> tuple[str, float]:
    """A panel's scale as (name, linthresh): symlog is linear within +-linthresh, 0.01 unless the panel says."""
    return scale if isinstance(scale, tuple) else (scale, 1e-2)


def _label_narrow_log_axis(ax, scale):
    """Ticks at 1, 2 and 5 of each power of ten on a log or symlog panel whose data span under two decades, which
    matplotlib would label with one tick or none (e.g. a temperature falling from 1 to 0.2)."""
    from matplotlib.ticker import (
        FuncFormatter,
        LogLocator,
        NullFormatter,
        SymmetricalLogLocator,
    )

    scale, linthresh = _scale_and_linthresh(scale)
    if scale not in ("log", "symlog"):
        return
    low, high = ax.dataLim.intervaly
    if not (np.isfinite(low) and np.isfinite(high)):
        return
    magnitudes = [abs(v) for v in (low, high) if abs(v) > (linthresh if scale == "symlog" else 0)]
    if scale == "symlog" and low < 0 < high:
        return  # both signs: the default ticks, either side of 0, read fine
    if len(magnitudes) == 2 and math.log10(max(magnitudes) / min(magnitudes)) < 2:
        subs = (1.0, 2.0, 5.0)
        ax.yaxis.set_major_locator(LogLocator(base=10, subs=subs) if scale == "log"
                                   else SymmetricalLogLocator(base=10, linthresh=linthresh, subs=subs))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())
