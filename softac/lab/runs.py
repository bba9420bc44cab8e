"""The run queue: every long run the book cites, declared once in ``book/runs.toml``, resumed exactly.

    softac runs status                       # what is done, what is left, in core-hours, per chapter
    softac runs work --jobs 2 --hours 3      # work through the unfinished runs, then checkpoint and stop
    softac runs work --ray ADDRESS           # the same queue on a Ray cluster (extra [scale])

Each run lives in its own folder under ``$SOFTAC_RUNS`` (default ``~/.cache/softac/runs``), outside the work
tree, so a fresh checkout on the same machine carries on where the last one stopped. A checkpoint holds the
whole training state (``Trainer.state_dict``: agent, buffer, random generators, the environment mid-episode)
and the evaluation rows so far; it is written atomically with a checksum, and the previous one is kept, so
a kill at any moment loses at most one checkpoint interval. A run resumed from a checkpoint produces the
same evaluation rows and weights, bit for bit, as one that never stopped (CPU, one thread).

Results are *published* into ``book/results/<folder>/``: ``<env>_seed<k>.csv`` (the evaluation rows),
``<env>_seed<k>.json`` (config, versions, CPU, steps/s, the command) and, where the plan asks, a small actor
file for the chapters' pictures. Chapters read them through ``Plan.results(experiment)``.
"""
from __future__ import annotations

import csv
import fcntl
import importlib
import io
import json
import math
import os
import platform
import re
import signal
import sys
import time
import tomllib
import uuid
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[2]  # softac/lab/runs.py -> the repository
DEFAULT_PLAN = ROOT / "book" / "runs.toml"
DEFAULT_RESULTS = ROOT / "book" / "results"
ROW_FIELDS = ("step", "return_mean", "return_std", "return_min", "return_max", "wall_time_s", "alpha")


def softac_trainer(run: "Run", config):
    """softac's own loop, for every agent of softac.baselines.AGENTS: the config's type picks the agent."""
    from softac.train import Trainer

    trainer = Trainer(run.env_id, seed=run.seed, config=config, capacity=run.steps, info_keys=run.info_keys)
    if run.bug:  # chapter 9's gallery: one line of the reference changed, in this trainer's agent only
        from softac.lab.bugs import plant

        plant(trainer, run.bug)
    return trainer


def _sb3_trainer(run: "Run", config):
    from softac.lab.sb3 import sb3_trainer  # imported here, so that softac works without Stable-Baselines3

    return sb3_trainer(run, config)


def _async_trainer(run: "Run", config):
    from softac.robot.async_sampling import async_trainer  # chapter 7: a sampler process beside the learner

    return async_trainer(run, config)


def _ppo_trainer(run: "Run", config):
    from softac.ppo import ppo_trainer  # on-policy: its own loop (rollouts), with Trainer's interface

    return ppo_trainer(run, config)


def _pixel_trainer(run: "Run", config):
    from softac.pixels import pixel_trainer  # chapter 11: an encoder before SAC's losses, a uint8 frame buffer

    return pixel_trainer(run, config)


@dataclass(frozen=True)
class Algorithm:
    """What a plan's ``algo = "..."`` names: the config class its ``config`` table is checked against, given as
    "module:Class" (imported when needed, so that ``softac runs status`` starts without torch), and
    factory(run, config) of an object with Trainer's interface: step(), step_count, agent.act(obs, deterministic),
    config, state_dict(), load_state_dict(), exact_resume. Calling it calls the factory."""

    factory: Callable
    config: str

    def config_class(self) -> type:
        module, name = self.config.split(":")
        return getattr(importlib.import_module(module), name)

    def __call__(self, run: "Run", config):
        return self.factory(run, config)


# algorithm name in the plan -> its Algorithm. Later chapters add theirs.
ALGORITHMS = {
    "sac": Algorithm(softac_trainer, "softac.sac:SACConfig"),
    "sb3-sac": Algorithm(_sb3_trainer, "softac.sac:SACConfig"),
    "ddpg": Algorithm(softac_trainer, "softac.baselines:DDPGConfig"),
    "td3": Algorithm(softac_trainer, "softac.baselines:TD3Config"),
    "sac-v1": Algorithm(softac_trainer, "softac.baselines:SACv1Config"),
    "ppo": Algorithm(_ppo_trainer, "softac.ppo:PPOConfig"),
    "sac-beta": Algorithm(softac_trainer, "softac.beta:SACBetaConfig"),
    "sac-async": Algorithm(_async_trainer, "softac.robot.async_sampling:AsyncSACConfig"),
    "crossq": Algorithm(softac_trainer, "softac.crossq:CrossQConfig"),  # chapter 10
    "sac-ln": Algorithm(softac_trainer, "softac.sac_layernorm:SACLayerNormConfig"),  # chapter 10
    "sac-pixels": Algorithm(_pixel_trainer, "softac.pixels:PixelSACConfig"),  # chapter 11: SAC from camera frames
}
# algorithms whose training state cannot be checkpointed (SB3 saves only by pickling, which the book never loads):
# a stopped run of one starts over from step 0, and the queue does not start one that the deadline would cut short
RESTARTS = {"sb3-sac"}  # (sac-async resumes approximately: its sampler's environment is not captured)
# algorithms whose actor can be exported as plain tensors (``export_actor = true``): checked when the plan loads,
# not when a run finishes hours later (an SB3 run cannot resume, so a failed export would lose the whole run)
EXPORTS_ACTOR = {"sac", "sac-beta", "td3", "ddpg", "sac-async"}  # sac-async: the learner's agent is a SAC
# what each learner's deterministic evaluation action is (SAC and SAC v1: tanh of the Gaussian's mean)
EVALUATION_ACTION = {"ddpg": "the actor's output, no exploration noise", "td3": "the actor's output, no exploration noise",
                     "ppo": "the Gaussian's mean, clipped to the box", "sac-beta": "the Beta's mean"}
# the plan's diagnostic options (softac.lab.diagnostics), each adding columns to every evaluation row, and the learners
# each applies to: the overestimation needs a Q critic, stochastic evaluation a stochastic policy with SAC's policy()
DIAGNOSTICS = {"measure_overestimation": {"sac", "sac-v1", "sac-beta", "td3", "ddpg", "sac-async"},
               "eval_stochastic": {"sac", "sac-v1", "sac-beta", "sac-async"},
               "dashboard": {"sac"}}  # chapter 9's (softac.lab.dashboard): a softac Trainer of SAC, not packed
# seed offsets of the diagnostics' own environments and noise (the deterministic evaluation uses seed + 10,000 +
# step): past any step count of the plan, so that no diagnostic episode starts where an evaluation episode does
OVERESTIMATION_SEED, STOCHASTIC_NOISE_SEED = 3_000_000, 4_000_000
EXPERIMENT_KEYS = {"name", "chapter", "algo", "envs", "seeds", "steps", "priority", "config", "results",
                   "eval_every", "eval_episodes", "checkpoint_every", "export_actor", "log_episodes", "description",
                   "info_keys", "start_from", "relabel", "bug", "eval_step_offset", *DIAGNOSTICS}
# learners whose trainer keeps the log of its training episodes (softac.train.Trainer.episodes); the same learners
# (softac.train.Trainer's) can keep info values in their buffer (``info_keys``) and continue another run
# (``start_from``, chapter 7's data reuse)
LOGS_EPISODES = {"sac", "sac-v1", "sac-beta", "td3", "ddpg", "crossq", "sac-ln"}
DEFAULT_KEYS = {"algo", "eval_every", "eval_episodes", "checkpoint_every", "priority"}
# a comparison declared before its runs ([[hypothesis]]): its claim, the two arms (each a list of experiments whose
# runs on each environment, at the arm's seeds, are one learner), the measure, the direction and the test
HYPOTHESIS_KEYS = {"name", "chapter", "declared", "claim", "envs", "step", "measure", "a", "b", "alternative",
                   "test", "alpha", "seeds_per_arm", "note", "perturbations", "sweep"}
# envs: the arm's own variant of each robot, in order; step: the arm's own step (a continuation counts its source's)
ARM_KEYS = {"label", "experiments", "seeds", "envs", "step"}
MEASURES = {"return": "the deterministic evaluation return (return_mean) at the declared step",
            "success_rate": "the percentage of the deterministic evaluation episodes at the declared step that ended "
                            "in success (success_rate: the env's info[\"success\"] at an episode's end)",
            "kept_share": "each exported actor's mean return at the largest size of each of the declared "
                          "perturbations, as a share of its own nominal return, from the committed sweep (``sweep``, "
                          "a CSV under book/results written by benchmarks/robustness.py); the tasks are the "
                          "perturbations"}
TESTS = {"rank": "one-sided: the mean over environments of P(A > B) (Mann-Whitney U / nm), its p from relabelling "
                 "the pooled seeds within each environment (softac.lab.stats.one_sided_p); one environment: the exact "
                 "one-sided Mann-Whitney test; for \"kept_share\" the same actors are measured under every "
                 "perturbation, so their labels are relabelled jointly across the perturbations"}


class PlanError(ValueError):
    """The plan file is wrong; the message names the file and line."""


class DamagedProgressError(ValueError):
    """A run's progress.json cannot be read; its checkpoints may be good (the next load rewrites it from them)."""


def runs_dir() -> Path:
    """Where checkpoints live: $SOFTAC_RUNS, else the user's cache folder."""
    if os.environ.get("SOFTAC_RUNS"):
        return Path(os.environ["SOFTAC_RUNS"]).expanduser()
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return cache / "softac" / "runs"


# ---------------------------------------------------------------------------------------------- the plan
@dataclass(frozen=True)
class Run:
    """One training run: an algorithm on an environment with a seed and a config. Its results are the rows of
    ``<results>/<env>_seed<seed>.csv``; experiments that need it at different step counts share it."""

    results: str
    env_id: str
    seed: int
    algo: str
    config: str  # JSON of the config overrides (hashable)
    eval_every: int
    eval_episodes: int
    checkpoint_every: int
    steps: int  # the largest step count any experiment needs
    export_actor: bool
    measure_overestimation: bool = False  # the rows get q_estimate, mc_return, soft_mc_return, bias, mc_states
    eval_stochastic: bool = False  # the rows get return_stochastic_mean, return_stochastic_std
    log_episodes: bool = False  # publish <run>_episodes.csv: every training episode's end step, return, length, ...
    info_keys: tuple = ()  # the environment's info values the replay buffer keeps (for relabelling its rewards)
    start_from: str = ""  # a continuation: the key of the run whose checkpoint at start_steps it starts from
    start_steps: int = 0
    relabel: bool = False  # a continuation on a reward variant: recompute every stored reward first (eq. relabel)
    dashboard: bool = False  # the rows get chapter 9's dashboard columns (softac.lab.dashboard.COLUMNS)
    bug: str = ""  # chapter 9: a bug of softac.lab.bugs.BUGS planted into the run's SAC.update (one line changed)
    # evaluation episodes seeded as if at step + eval_step_offset: a fresh run measured against a continuation of an
    # N-step source sets N, so that both meet the same start states at equal new steps
    eval_step_offset: int = 0

    @property
    def key(self) -> str:
        return f"{self.results}/{self.env_id}_seed{self.seed}"

    @property
    def overrides(self) -> dict:
        return json.loads(self.config)

    def fingerprint(self) -> dict:
        """What makes two runs the same run (a checkpoint from a different one must not be resumed)."""
        fingerprint = {"algo": self.algo, "env_id": self.env_id, "seed": self.seed, "config": self.overrides,
                       "eval_every": self.eval_every, "eval_episodes": self.eval_episodes}
        if self.info_keys:
            fingerprint["info_keys"] = list(self.info_keys)
        if self.start_from:
            fingerprint |= {"start_from": self.start_from, "start_steps": self.start_steps, "relabel": self.relabel}
        if self.bug:  # a planted bug changes the training (named only when set, as the options below)
            fingerprint["bug"] = self.bug
        if self.eval_step_offset:  # named only when set, so that older runs keep their fingerprint
            fingerprint["eval_step_offset"] = self.eval_step_offset
        # a diagnostic changes the rows, not the training; named only when on, so that the checkpoints of runs
        # without one keep the fingerprint they were made with
        return fingerprint | {option: True for option in DIAGNOSTICS if getattr(self, option)}


@dataclass(frozen=True)
class Item:
    """A run that an experiment needs up to ``steps``."""

    experiment: str
    chapter: int
    run: Run
    steps: int
    priority: int


@dataclass(frozen=True)
class Arm:
    """One side of a declared comparison: per environment, the runs (by key) that make it, one per seed."""

    label: str
    experiments: tuple[str, ...]
    runs: dict  # env_id -> {seed: run key}
    step: int = 0  # where its runs are read (0: the hypothesis's step)


@dataclass(frozen=True)
class Hypothesis:
    """A comparison declared in the plan before its runs: "A ends above B" (alternative "greater") or below
    ("less"), on ``measure`` at ``step``, read by ``test`` at ``alpha``."""

    name: str
    chapter: int
    declared: str
    claim: str
    envs: tuple[str, ...]
    step: int
    measure: str
    a: Arm
    b: Arm
    alternative: str
    test: str
    alpha: float
    seeds_per_arm: int
    note: str = ""
    perturbations: tuple[str, ...] = ()  # measure "kept_share": the tasks
    sweep: str = ""  # measure "kept_share": the sweep's CSV, relative to the results folder

    @property
    def tasks(self) -> tuple[str, ...]:
        """What the test stratifies over: the robots, or for "kept_share" the perturbations."""
        return self.perturbations if self.measure == "kept_share" else self.envs


@dataclass
class Plan:
    path: Path
    items: list[Item]
    experiments: dict[str, dict] = field(default_factory=dict)
    results_root: Path = DEFAULT_RESULTS
    hypotheses: dict[str, Hypothesis] = field(default_factory=dict)

    @property
    def runs(self) -> dict[str, Run]:
        return {item.run.key: item.run for item in self.items}

    def items_of(self, experiment: str) -> list[Item]:
        if experiment not in self.experiments:
            raise KeyError(f"no experiment {experiment!r} in {self.path}; it has {sorted(self.experiments)}")
        return [item for item in self.items if item.experiment == experiment]

    def rows(self, experiment: str) -> list[dict]:
        """Every published evaluation row of an experiment's runs, up to its step count, each with its run's
        env_id and seed, as floats (a run's CSV without an ``alpha`` column gives nan there)."""
        items = self.items_of(experiment)
        limit = max(item.steps for item in items)
        out = []
        for item in items:
            path = self.results_root / f"{item.run.key}.csv"
            for row in csv.DictReader(path.open()) if path.exists() else []:
                values = {k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()}
                if values["step"] <= limit:
                    out.append({"env_id": item.run.env_id, "seed": item.run.seed, **values,
                                "step": int(values["step"])})
        return out

    def results(self, experiment: str) -> dict[str, dict]:
        """The published results of an experiment's runs up to its step count, as ``softac.lab.published.load_runs``
        returns them ({env_id: {"steps", "returns" (seeds, T), "seeds", "meta"}}); unpublished runs are absent."""
        from softac.lab.published import load_runs

        items = self.items_of(experiment)
        paths = [self.results_root / f"{item.run.key}.csv" for item in items]
        loaded = load_runs([p for p in paths if p.exists()])
        limit = max(item.steps for item in items)  # a run shared with a longer experiment has rows beyond this
        for run in loaded.values():
            keep = run["steps"] <= limit
            run["steps"], run["returns"] = run["steps"][keep], run["returns"][:, keep]
        return loaded


def _line_of(text: str, experiment_index: int, key: str | None = None, table: str = "experiment") -> int:
    """1-based line of the ``experiment_index``-th [[table]] header, or of ``key`` inside that table."""
    lines = text.splitlines()
    headers = [i for i, line in enumerate(lines) if re.fullmatch(rf"\s*\[\[\s*{table}\s*\]\]\s*(#.*)?", line)]
    if experiment_index >= len(headers):
        return 1
    start = headers[experiment_index]
    end = headers[experiment_index + 1] if experiment_index + 1 < len(headers) else len(lines)
    if key is not None:
        for i in range(start, end):
            if re.match(rf"\s*{re.escape(key)}\s*=", lines[i]):
                return i + 1
    return start + 1


def load_plan(path=None, results_root=None) -> Plan:
    """Read and check the plan: unknown keys, algorithms, environments or config fields are errors naming
    the line; so is one run defined two different ways by two experiments."""
    import gymnasium as gym

    path = Path(path) if path is not None else DEFAULT_PLAN
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise PlanError(f"{path}: {err}") from None
    defaults = data.get("defaults", {})
    unknown = set(defaults) - DEFAULT_KEYS
    if unknown:
        raise PlanError(f"{path}: unknown keys in [defaults]: {sorted(unknown)} (allowed: {sorted(DEFAULT_KEYS)})")
    extra = set(data) - {"defaults", "experiment", "hypothesis"}
    if extra:
        raise PlanError(f"{path}: unknown tables {sorted(extra)}; a plan has [defaults], [[experiment]] and "
                        "[[hypothesis]] entries")
    items, runs, experiments = [], {}, {}
    for index, entry in enumerate(data.get("experiment", [])):
        def fail(message, key=None):
            raise PlanError(f"{path}, line {_line_of(text, index, key)}: {message}")

        unknown = set(entry) - EXPERIMENT_KEYS
        if unknown:
            fail(f"unknown key {sorted(unknown)[0]!r} (allowed: {sorted(EXPERIMENT_KEYS)})", sorted(unknown)[0])
        for key in ("name", "chapter", "envs", "seeds", "steps", "results"):
            if key not in entry:
                fail(f"experiment has no {key!r}")
        spec = {**{"algo": "sac", "eval_every": 5000, "eval_episodes": 10, "checkpoint_every": 5000,
                   "priority": 1}, **defaults, **entry}
        name = spec["name"]
        if not isinstance(name, str) or not name:
            fail(f"name must be a non-empty string, got {name!r}", "name")
        if name in experiments:
            fail(f"experiment name {name!r} is used twice", "name")
        if spec["algo"] not in ALGORITHMS:
            fail(f"unknown algorithm {spec['algo']!r}; known: {', '.join(ALGORITHMS)}", "algo")
        for key in ("envs", "seeds"):
            if not (isinstance(spec[key], list) and spec[key]):
                fail(f"{key} must be a non-empty list, got {spec[key]!r}", key)
        # results names a folder under book/results and under $SOFTAC_RUNS: one plain name, nothing that escapes
        if not (isinstance(spec["results"], str) and re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", spec["results"])):
            fail(f"results must be a folder name (letters, digits, '_', '-', '.'), got {spec['results']!r}", "results")
        for env_id in spec["envs"]:
            if not isinstance(env_id, str):
                fail(f"envs must be environment ids (strings), got {env_id!r}", "envs")
            try:
                import softac.envs  # noqa: F401  registers softac's own ids (softac/Biped-v0, chapter 7's variants)

                gym.spec(env_id)
            except gym.error.Error as err:
                fail(f"unknown environment {env_id!r} ({err})", "envs")
        config_class = ALGORITHMS[spec["algo"]].config_class()  # each algorithm's own: TD3Config for "td3"
        if not isinstance(spec.get("config", {}), dict):
            fail(f"config must be a table of {config_class.__name__} fields, got {spec['config']!r}", "config")
        try:
            config_class.from_dict(spec.get("config", {}))
        except (ValueError, TypeError) as err:
            fail(str(err), "config")
        is_int = lambda value: isinstance(value, int) and not isinstance(value, bool)  # TOML's true is an int here
        for key in ("steps", "eval_every", "eval_episodes", "checkpoint_every"):
            if not (is_int(spec[key]) and spec[key] >= 1):
                fail(f"{key} must be a positive integer, got {spec[key]!r}", key)
        for key in ("chapter", "priority"):
            if not (is_int(spec[key]) and spec[key] >= 0):
                fail(f"{key} must be a non-negative integer, got {spec[key]!r}", key)
        if not all(is_int(s) and s >= 0 for s in spec["seeds"]):
            fail(f"seeds must be non-negative integers, got {spec['seeds']!r}", "seeds")
        if not (is_int(spec.get("eval_step_offset", 0)) and spec.get("eval_step_offset", 0) >= 0):
            fail(f"eval_step_offset must be a non-negative integer, got {spec['eval_step_offset']!r}",
                 "eval_step_offset")
        if not isinstance(spec.get("export_actor", False), bool):
            fail(f"export_actor must be true or false, got {spec['export_actor']!r}", "export_actor")
        if spec.get("export_actor", False) and spec["algo"] not in EXPORTS_ACTOR:
            fail(f"export_actor = true, but a {spec['algo']!r} actor cannot be exported as plain tensors "
                 f"(only {', '.join(sorted(EXPORTS_ACTOR))}); the run would fail when it finishes", "export_actor")
        if not isinstance(spec.get("log_episodes", False), bool):
            fail(f"log_episodes must be true or false, got {spec['log_episodes']!r}", "log_episodes")
        if spec.get("log_episodes", False) and spec["algo"] not in LOGS_EPISODES:
            fail(f"log_episodes = true, but a {spec['algo']!r} trainer keeps no episode log "
                 f"(only {', '.join(sorted(LOGS_EPISODES))})", "log_episodes")
        for option, learners in DIAGNOSTICS.items():
            if not isinstance(spec.get(option, False), bool):
                fail(f"{option} must be true or false, got {spec[option]!r}", option)
            if spec.get(option, False) and spec["algo"] not in learners:
                fail(f"{option} = true, but it does not apply to {spec['algo']!r} (only {', '.join(sorted(learners))})",
                     option)
        info_keys = spec.get("info_keys", [])
        if not (isinstance(info_keys, list) and all(isinstance(k, str) and k for k in info_keys)
                and len(set(info_keys)) == len(info_keys)):
            fail(f"info_keys must be a list of distinct names of the environment's info values, got {info_keys!r}",
                 "info_keys")
        if info_keys and spec["algo"] not in LOGS_EPISODES:
            fail(f"info_keys: a {spec['algo']!r} learner's buffer cannot keep info values "
                 f"(only {', '.join(sorted(LOGS_EPISODES))})", "info_keys")
        _check_bug(spec, fail)
        source = _continuation_source(spec, experiments, fail)
        if source is not None:
            info_keys = source.get("info_keys", [])  # the buffer it continues keeps what the source's kept
        experiments[name] = spec
        for env_id in spec["envs"]:
            for seed in spec["seeds"]:
                source_key = f"{source['results']}/{source['envs'][0]}_seed{seed}" if source is not None else ""
                run = Run(spec["results"], env_id, seed, spec["algo"], json.dumps(spec.get("config", {}), sort_keys=True),
                          spec["eval_every"], spec["eval_episodes"], spec["checkpoint_every"], spec["steps"],
                          bool(spec.get("export_actor", False)), **{o: spec.get(o, False) for o in DIAGNOSTICS},
                          log_episodes=bool(spec.get("log_episodes", False)), info_keys=tuple(info_keys),
                          start_from=source_key, start_steps=source["steps"] if source is not None else 0,
                          relabel=bool(spec.get("relabel", False)), bug=spec.get("bug", ""),
                          eval_step_offset=spec.get("eval_step_offset", 0))
                if run.key in runs:
                    first = runs[run.key]
                    if first.fingerprint() != run.fingerprint() or first.checkpoint_every != run.checkpoint_every:
                        fail(f"run {run.key} is defined differently here than by an earlier experiment "
                             f"({first.fingerprint()} vs {run.fingerprint()})")
                    run = Run(**{**asdict(first), "steps": max(first.steps, run.steps),
                                 "export_actor": first.export_actor or run.export_actor})
                runs[run.key] = run
                items.append(Item(name, int(spec["chapter"]), run, spec["steps"], int(spec["priority"])))
    # every item refers to its run's final definition (largest step count, actor export if anyone asks)
    items = [Item(i.experiment, i.chapter, runs[i.run.key], i.steps, i.priority) for i in items]
    for run in runs.values():  # a continuation needs its source's checkpoint at start_steps: the newest one kept
        if run.start_from and runs[run.start_from].steps != run.start_steps:
            raise PlanError(f"{path}: run {run.key} starts from {run.start_from} at {run.start_steps:,} steps, but "
                            f"another experiment trains that run on to {runs[run.start_from].steps:,}, past the "
                            "checkpoint it needs")
    hypotheses = _hypotheses(data.get("hypothesis", []), experiments, items, path, text)
    return Plan(path, items, experiments, Path(results_root) if results_root is not None else DEFAULT_RESULTS,
                hypotheses)


def training_fingerprint(run: Run) -> dict:
    """What makes two runs of different experiments the same learner: algorithm, environment, the config with its
    defaults filled in (``{}`` and ``{fused_update = true}`` are one SAC) and the evaluation protocol. Not the seed,
    the results folder or a diagnostic (which changes the rows, not the training)."""
    config = ALGORITHMS[run.algo].config_class().from_dict(run.overrides)
    resolved = {f.name: getattr(config, f.name) for f in fields(config)}
    resolved = {k: list(v) if isinstance(v, tuple) else v for k, v in resolved.items()}
    return {"algo": run.algo, "env_id": run.env_id, "config": resolved, "eval_every": run.eval_every,
            "eval_episodes": run.eval_episodes, "start_from": run.start_from.split("/")[0] if run.start_from else "",
            "start_steps": run.start_steps, "relabel": run.relabel, "bug": run.bug,
            **({"eval_step_offset": run.eval_step_offset} if run.eval_step_offset else {})}


def _hypotheses(entries: list, experiments: dict, items: list, path: Path, text: str) -> dict[str, Hypothesis]:
    """Read and check the [[hypothesis]] tables: every arm's experiments exist and, on each environment, give one
    run per declared seed, all the same learner (``training_fingerprint``) and evaluated at the declared step."""
    out = {}
    for index, entry in enumerate(entries):
        def fail(message, key=None):
            raise PlanError(f"{path}, line {_line_of(text, index, key, 'hypothesis')}: {message}")

        unknown = set(entry) - HYPOTHESIS_KEYS
        if unknown:
            fail(f"unknown key {sorted(unknown)[0]!r} (allowed: {sorted(HYPOTHESIS_KEYS)})", sorted(unknown)[0])
        for key in sorted(HYPOTHESIS_KEYS - {"note", "measure", "test", "alpha", "perturbations", "sweep"}):
            if key not in entry:
                fail(f"hypothesis has no {key!r}")
        spec = {"measure": "return", "test": "rank", "alpha": 0.05, "note": "", **entry}
        name = spec["name"]
        if not (isinstance(name, str) and name) or name in out:
            fail(f"name must be a non-empty string used once, got {name!r}", "name")
        for key in ("claim", "declared"):
            if not (isinstance(spec[key], str) and spec[key].strip()):
                fail(f"{key} must be a non-empty string, got {spec[key]!r}", key)
        if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", spec["declared"]):
            fail(f"declared must be a date YYYY-MM-DD, got {spec['declared']!r}", "declared")
        if spec["measure"] not in MEASURES:
            fail(f"unknown measure {spec['measure']!r}; known: {', '.join(MEASURES)}", "measure")
        if spec["test"] not in TESTS:
            fail(f"unknown test {spec['test']!r}; known: {', '.join(TESTS)}", "test")
        if spec["alternative"] not in ("greater", "less"):
            fail(f"alternative must be 'greater' (A above B) or 'less', got {spec['alternative']!r}", "alternative")
        if not (isinstance(spec["alpha"], float) and 0 < spec["alpha"] < 1):
            fail(f"alpha must be a number in (0, 1), got {spec['alpha']!r}", "alpha")
        is_count = lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1
        for key in ("chapter", "step", "seeds_per_arm"):
            if not is_count(spec[key]):
                fail(f"{key} must be a positive integer, got {spec[key]!r}", key)
        if not (isinstance(spec["envs"], list) and spec["envs"] and all(isinstance(e, str) for e in spec["envs"])):
            fail(f"envs must be a non-empty list of environment ids, got {spec['envs']!r}", "envs")
        arms = []
        for side in ("a", "b"):
            arm = spec[side]
            if not isinstance(arm, dict) or set(arm) - ARM_KEYS or not {"label", "experiments", "seeds"} <= set(arm):
                fail(f"{side} must be a table with {sorted(ARM_KEYS)}, got {arm!r}", side)
            if not all(e in experiments for e in arm["experiments"]):
                missing = [e for e in arm["experiments"] if e not in experiments]
                fail(f"{side}: no experiment {missing[0]!r} in the plan", side)
            seeds = arm["seeds"]
            if not (isinstance(seeds, list) and len(seeds) == spec["seeds_per_arm"] and len(set(seeds)) == len(seeds)
                    and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
                fail(f"{side}: seeds must be {spec['seeds_per_arm']} distinct seeds (seeds_per_arm), got {seeds!r}", side)
            arm_envs = arm.get("envs", spec["envs"])
            if not (isinstance(arm_envs, list) and len(arm_envs) == len(spec["envs"])):
                fail(f"{side}: envs must name the arm's environment for each of {spec['envs']}, got {arm_envs!r}", side)
            arm_step = arm.get("step", spec["step"])
            if not (isinstance(arm_step, int) and not isinstance(arm_step, bool) and arm_step >= 1):
                fail(f"{side}: step must be a positive integer, got {arm_step!r}", side)
            runs, fingerprints = {}, {}
            for task, env_id in zip(spec["envs"], arm_envs):
                found = {}
                for item in items:
                    if (item.experiment in arm["experiments"] and item.run.env_id == env_id
                            and item.run.seed in seeds):
                        if item.steps < arm_step:
                            fail(f"{side}: experiment {item.experiment!r} trains {env_id} only to {item.steps:,} "
                                 f"steps, short of the declared step {arm_step:,}", side)
                        if arm_step % item.run.eval_every:
                            fail(f"{side}: {item.run.key} is not evaluated at step {arm_step:,}", side)
                        if spec["measure"] == "kept_share" and not item.run.export_actor:
                            fail(f"{side}: {item.run.key} exports no actor for the sweep to perturb", side)
                        if found.get(item.run.seed, item.run.key) != item.run.key:
                            fail(f"{side}: seed {item.run.seed} on {env_id} is given by two runs "
                                 f"({found[item.run.seed]} and {item.run.key})", side)
                        found[item.run.seed] = item.run.key
                        fingerprints.setdefault(env_id, []).append((item.run.key, training_fingerprint(item.run)))
                missing = sorted(set(seeds) - set(found))
                if missing:
                    fail(f"{side}: no run of {arm['experiments']} on {env_id} with seeds {missing}", side)
                first_key, first = fingerprints[env_id][0]
                for key, other in fingerprints[env_id][1:]:
                    if other != first:
                        differ = sorted(k for k in first if first[k] != other[k] and k != "config") + sorted(
                            f"config.{k}" for k in first["config"] if first["config"][k] != other["config"].get(k))
                        fail(f"{side}: {first_key} and {key} are different learners (they differ in {differ}); "
                             "an arm pools only runs that are the same run but for the seed", side)
                runs[task] = dict(sorted(found.items()))
            arms.append(Arm(arm["label"], tuple(arm["experiments"]), runs, arm_step))
        shared = {k for env in spec["envs"] for k in arms[0].runs[env].values()} & {
            k for env in spec["envs"] for k in arms[1].runs[env].values()}
        if shared:
            fail(f"the two arms share runs {sorted(shared)[:3]}", "b")
        perturbations, sweep = spec.get("perturbations", []), spec.get("sweep", "")
        if spec["measure"] == "kept_share":
            from softac.robot.perturb import PERTURBATIONS

            if not (isinstance(perturbations, list) and perturbations and set(perturbations) <= set(PERTURBATIONS)):
                fail(f"perturbations must be a list of {sorted(PERTURBATIONS)}, got {perturbations!r}", "perturbations")
            if len(spec["envs"]) != 1 or not (isinstance(sweep, str) and sweep.endswith(".csv")):
                fail("a kept_share comparison has one robot and names its sweep's CSV (sweep = \"...csv\")", "sweep")
        elif perturbations or sweep:
            fail("perturbations and sweep belong to measure = \"kept_share\"", "perturbations")
        out[name] = Hypothesis(name, spec["chapter"], spec["declared"], spec["claim"].strip(), tuple(spec["envs"]),
                               spec["step"], spec["measure"], arms[0], arms[1], spec["alternative"], spec["test"],
                               spec["alpha"], spec["seeds_per_arm"], spec["note"], tuple(perturbations), sweep)
    return out


def _check_bug(spec: dict, fail):
    """A planted bug (chapter 9): a name of softac.lab.bugs.BUGS, in SAC run with SAC.update, from its own start."""
    if "bug" not in spec:
        return
    from softac.lab.bugs import BUGS

    if spec["bug"] not in BUGS:
        fail(f"unknown bug {spec['bug']!r}; softac.lab.bugs has {', '.join(BUGS)}", "bug")
    if spec["algo"] != "sac":
        fail(f"bugs are planted into SAC, not {spec['algo']!r}", "bug")
    if spec.get("config", {}).get("fused_update", True) is not False:
        fail("a planted bug changes SAC.update's pieces, which the fused update does not call: set "
             "config = { fused_update = false } (and the same in the healthy arm it is compared with)", "bug")
    if "start_from" in spec:
        fail("a planted bug is part of a run from its start: it cannot continue another experiment's run", "bug")


def _continuation_source(spec: dict, experiments: dict, fail) -> dict | None:
    """The experiment a continuation (``start_from = "name"``) starts from, checked: an earlier experiment of the
    same learner on one environment, with every seed the continuation has, fewer steps than its ``steps`` (a step
    count, as the Trainer counts: the source's steps included), and the source's config (the checkpoint's)."""
    if "relabel" in spec and not isinstance(spec["relabel"], bool):
        fail(f"relabel must be true or false, got {spec['relabel']!r}", "relabel")
    if "start_from" not in spec:
        if spec.get("relabel", False):
            fail("relabel = true needs start_from (the run whose stored transitions are relabelled)", "relabel")
        return None
    name = spec["start_from"]
    if not isinstance(name, str) or name not in experiments:
        fail(f"start_from names {name!r}, which is not an earlier experiment of the plan", "start_from")
    source = experiments[name]
    if "start_from" in source:
        fail(f"start_from: {name!r} is itself a continuation; start from the run it continues", "start_from")
    if spec["algo"] not in LOGS_EPISODES or spec["algo"] != source["algo"]:
        fail(f"start_from: a continuation trains the source's learner with softac's Trainer; here algo "
             f"{spec['algo']!r}, the source's {source['algo']!r}", "start_from")
    if len(source["envs"]) != 1:
        fail(f"start_from: {name!r} has {len(source['envs'])} environments; a source must have one", "start_from")
    import gymnasium as gym

    (source_env,) = source["envs"]
    for env_id in spec["envs"]:  # stored transitions are valid experience only of the robot that collected them
        if env_id != source_env and gym.spec(env_id).kwargs.get("base_id") != source_env:
            fail(f"start_from: {env_id!r} is neither {name!r}'s environment {source_env!r} nor a reward variant of it "
                 "(softac.robot.relabel.register_reward_variant): its stored transitions are another robot's", "envs")
    missing = sorted(set(spec["seeds"]) - set(source["seeds"]))
    if missing:
        fail(f"start_from: {name!r} has no seeds {missing}", "seeds")
    if spec.get("steps", 0) <= source["steps"]:
        fail(f"steps ({spec['steps']:,}) counts from the source's start, so it must exceed the source's "
             f"{source['steps']:,}", "steps")
    if "config" in spec and spec["config"] != source.get("config", {}):
        fail("a continuation trains with its source's config (its checkpoint's); leave config out", "config")
    spec["config"] = source.get("config", {})
    if "info_keys" in spec:
        fail("a continuation keeps its source's info_keys; leave them out", "info_keys")
    if spec.get("relabel", False):
        from softac.robot.relabel import reward_of

        for env_id in spec["envs"]:
            try:
                keys = reward_of(env_id).info_keys
            except ValueError as err:
                fail(f"relabel = true: {err}", "envs")
            absent = [k for k in keys if k not in source.get("info_keys", [])]
            if absent:
                fail(f"relabel = true: {env_id}'s reward reads info values {absent} that {name!r} does not keep "
                     "(add them to its info_keys)", "relabel")
    return source


# ---------------------------------------------------------------------------------------------- one run's files
class RunFiles:
    """A run's folder under runs_dir(): checkpoints (the newest two kept), progress.json, and a lock."""

    KEEP = 2

    def __init__(self, run: Run, root: Path | None = None):
        self.run = run
        self.folder = (root or runs_dir()) / run.results / f"{run.env_id}_seed{run.seed}"

    def checkpoints(self) -> list[Path]:
        """Newest first."""
        return sorted(self.folder.glob("ckpt-*.pt"), reverse=True)

    def progress(self) -> dict | None:
        """The newest checkpoint's metadata as progress.json has it; None if there is none. A damaged file (cut short
        by a crash before its data reached the disk, from before it was written durably) is DamagedProgressError."""
        path = self.folder / "progress.json"
        if not path.exists():
            return None
        try:
            progress = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise DamagedProgressError(f"{self.run.key}: {path} is damaged ({err})") from None
        if not (isinstance(progress, dict) and isinstance(progress.get("steps_done"), int)):
            raise DamagedProgressError(f"{self.run.key}: {path} is damaged (no steps_done)")
        return progress

    def save(self, trainer_state: dict, rows: list[dict], meta: dict):
        from softac.checkpoint import atomic_save

        self.folder.mkdir(parents=True, exist_ok=True)
        step = meta["steps_done"]
        atomic_save({"trainer": trainer_state, "rows": json.dumps(rows), "meta": json.dumps(meta)},
                    self.folder / f"ckpt-{step:010d}.pt")
        self._write_progress(meta)
        for old in self.checkpoints()[self.KEEP:]:
            old.unlink(missing_ok=True)
            old.with_name(old.name + ".sha256").unlink(missing_ok=True)
        for stray in [*self.folder.glob(".ckpt-*.tmp*"), *self.folder.glob(".progress.json.tmp*")]:
            stray.unlink(missing_ok=True)  # left by a write that was killed

    def _write_progress(self, meta: dict):
        from softac.checkpoint import write_atomically

        write_atomically(self.folder / "progress.json", lambda f: f.write(json.dumps(meta, indent=1).encode()))

    def load(self) -> tuple[dict, list[dict], dict] | None:
        """The newest good checkpoint as (trainer state, rows, meta); None if there is none. The caller holds the
        run's lock: bad checkpoints are set aside (renamed *.bad), and progress.json is made to match."""
        from softac.checkpoint import latest_good

        checkpoints = self.checkpoints()
        found = latest_good(checkpoints, required=("trainer", "rows", "meta"))
        # set aside the bad ones newer than the good one (every one, if none is good): else pruning would keep them
        # and delete the good ones (or the restarted run's own first ones), and every load would warn again
        bad = checkpoints if found is None else checkpoints[: checkpoints.index(found[0])]
        for path in bad:
            self._set_aside(path)
        if found is None:
            if bad:
                if (self.folder / "progress.json").exists():  # it describes the bad checkpoints
                    self._set_aside(self.folder / "progress.json")
                print(f"softac: warning: {self.run.key}: none of its {len(bad)} checkpoints in {self.folder} can be "
                      f"loaded; they are set aside as *.bad, and the run starts again from step 0", file=sys.stderr)
            return None
        state = found[1]
        meta = json.loads(state["meta"])
        try:
            current = self.progress()
        except DamagedProgressError:
            current = None
        if current != meta:  # damaged, or describing a checkpoint set aside, or a write killed before it
            self._write_progress(meta)
        return state["trainer"], json.loads(state["rows"]), meta

    @staticmethod
    def _set_aside(path: Path):
        """Rename ``path`` (and its checksum) to ``<name>.bad`` (``.bad2``, ... if taken): kept for a person to look
        at, invisible to the queue."""
        suffix = next(s for s in (f".bad{n or ''}" for n in range(1_000_000))
                      if not path.with_name(path.name + s).exists())
        path.rename(path.with_name(path.name + suffix))
        sidecar = path.with_name(path.name + ".sha256")
        if sidecar.exists():  # beside the renamed file, where load_verified looks for it
            sidecar.rename(path.with_name(path.name + suffix + ".sha256"))

    def busy(self) -> bool:
        """Whether a worker holds this run's lock right now."""
        if not (self.folder / "lock").exists():
            return False
        with open(self.folder / "lock") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(handle, fcntl.LOCK_UN)
        return False

    def lock(self):
        """An exclusive lock on this run, or None if another worker holds it. The OS releases it when the
        holder dies, so a killed worker never leaves a run locked."""
        self.folder.mkdir(parents=True, exist_ok=True)
        handle = open(self.folder / "lock", "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            return None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{platform.node()} pid {os.getpid()}\n")
        handle.flush()
        return handle


# ---------------------------------------------------------------------------------------------- publishing
def _package_version(name: str) -> str | None:
    """An installed distribution's version, or None where it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


def _cpu_name() -> str:
    cpuinfo = Path("/proc/cpuinfo")
    for line in cpuinfo.read_text().splitlines() if cpuinfo.exists() else []:
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _rows_csv(rows: list[dict]) -> str:
    out = io.StringIO()
    extra = [k for k in dict.fromkeys(k for row in rows for k in row) if k not in ROW_FIELDS]  # the diagnostics'
    writer = csv.DictWriter(out, fieldnames=[*ROW_FIELDS, *extra], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def _plain_csv(rows: list[dict]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]) if rows else ["step", "return", "length", "terminated"],
                            lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def published_meta(run: Run, results_root: Path = DEFAULT_RESULTS) -> dict | None:
    path = results_root / f"{run.key}.json"
    return json.loads(path.read_text()) if path.exists() else None


def publish(run: Run, rows: list[dict], meta: dict, results_root: Path = DEFAULT_RESULTS, actor: dict | None = None,
            episodes: list[dict] | None = None):
    """Write the run's CSV and metadata (and actor) into the book's results, unless the published copy is
    further along (e.g. a result measured before the queue existed, which a restarted run must not overwrite
    until it has caught up, or a later checkpoint of this very run). Returns whether it wrote."""
    import torch

    stem = results_root / run.key
    stem.parent.mkdir(parents=True, exist_ok=True)
    folder = os.open(stem.parent, os.O_RDONLY)
    try:
        # one publisher at a time per results folder (a Ray driver and a worker), so the check below and the
        # writes after it cannot interleave; a lock on the folder itself, so the book's tree gets no lock file
        fcntl.flock(folder, fcntl.LOCK_EX)
        old = published_meta(run, results_root)
        if old is not None and old.get("steps_done", 0) > meta["steps_done"]:
            # another incarnation further along, or a stale copy of this one (a Ray driver publishing what a task
            # returned after a later worker carried the run on): the published results never step backwards
            return False
        # each file whole or not at all (a worker killed mid-publish); the JSON last: it marks the publish complete
        if actor is not None:
            _replace_file(stem.with_name(stem.name + "_actor.pt"), lambda f: torch.save(actor, f))
        if episodes is not None:
            _replace_file(stem.with_name(stem.name + "_episodes.csv"), lambda f: f.write(_plain_csv(episodes).encode()))
        _replace_file(stem.with_name(stem.name + ".csv"), lambda f: f.write(_rows_csv(rows).encode()))
        _replace_file(stem.with_name(stem.name + ".json"), lambda f: f.write((json.dumps(meta, indent=2) + "\n").encode()))
        return True
    finally:
        os.close(folder)  # releases the lock


def _replace_file(path: Path, write):
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with tmp.open("wb") as f:
        write(f)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------------- working on a run
class RunSkipped(Exception):
    """The queue chose not to start a run (one that restarts, which the deadline would cut short)."""


UNMEASURED_STEPS_PER_S = 20.0
# the status table's guess for an algorithm that has no run measured yet, where another algorithm's rate would be far
# off: PPO updates once per 2,048-step rollout, ~2,000 steps per CPU-second on Hopper-v5 at one thread (measured once,
# session 5, loaded AMD EPYC), against SAC's ~100
# sac-pixels: a convolutional encoder's update, not a state SAC's ~100 steps/s. A learning step measured before its
# runs (benchmarks/pixel_update.py, book/results/ch11_pixel_update.json, after the encoder went channels-last):
# 125 ms of CPU time on the claw (three 48 x 48 frames), 50 ms on the pixel pendulum (32 x 32). An (algo, env) key
# is read before the algorithm's own.
ASSUMED_STEPS_PER_CPU_S = {"ppo": 2000.0, "sac-pixels": 8.0, ("sac-pixels", "softac/PendulumPixels-v0"): 20.0}


def price_per_step(algo: str, env_id: str, own: float | None,
                   measured: dict[tuple[str, str], list[float]]) -> tuple[float | None, bool]:
    """CPU-seconds per environment step of a run of ``algo`` on ``env_id``, and whether that is a guess ('~' in
    ``softac runs status``): the run's own cost (``own``), else the median of its algorithm's runs on the same
    robot; failing both, a guess: the assumed rate (ASSUMED_STEPS_PER_CPU_S, the robot's, else the algorithm's),
    else the median of any algorithm on the same robot, else of every run (an algorithm's cost per step can differ
    10x: PPO). None: no run measured anywhere. ``measured``: (algo, env_id) -> each measured run's CPU-seconds per step. The status
    table and chapters' ``results.experiment_state`` both price with it, so the two never disagree."""
    if own:
        return own, False
    if measured.get((algo, env_id)):
        return float(np.median(measured[algo, env_id])), False
    for key in ((algo, env_id), algo):
        if key in ASSUMED_STEPS_PER_CPU_S:
            return 1.0 / ASSUMED_STEPS_PER_CPU_S[key], True
    same_env = [c for (_, env), costs in measured.items() if env == env_id for c in costs]
    every = [c for costs in measured.values() for c in costs]
    if same_env or every:
        return float(np.median(same_env or every)), True
    return None, False


WHOLE_RUNS_MARGIN = 1.15  # --whole-runs starts a run only if 1.15 times its estimated time fits: rates drift with load


def _check_time_to_finish(run: Run, target: int, stop: "Stop", results_root: Path, steps_done: int = 0,
                          packed: int = 1):
    """For a run that cannot resume (or any run, under ``--whole-runs``: one cut short on this machine is lost if the
    next session gets another): raise RunSkipped if, at the steps/s measured for this algorithm and robot, it would
    not go from ``steps_done`` to ``target`` before the deadline. ``packed``: the runs in its process; a rate
    measured at another pack size is converted at equal throughput per process (the conversion errs towards not
    starting a pack: packing raises the throughput)."""
    if stop.deadline is None:
        return
    metas = [json.loads(path.read_text()) for path in (results_root / run.results).glob(f"{run.env_id}_seed*.json")]
    metas = [m for m in metas if m.get("algo") == run.algo]
    size = lambda m: 1 + len(m.get("packed_with", []))  # noqa: E731  (the runs in the process that made m)
    if packed > 1 or any(size(m) > 1 for m in metas):  # a rate at this pack size, else one converted to it
        metas = [m for m in metas if size(m) == packed] or [
            {**m, **{k: m[k] * size(m) / packed for k in ("env_steps_per_s", "learning_steps_per_s") if m.get(k)}}
            for m in metas]
    # a finished run's whole-run rate; else a stopped one's learning-phase rate (slower than the whole run's: the
    # estimate errs towards not starting). A stopped run's whole-run rate would count the fast random phase.
    rates = [m["env_steps_per_s"] for m in metas if m.get("finished") and m.get("env_steps_per_s")] or [
        m["learning_steps_per_s"] for m in metas if m.get("learning_steps_per_s")]
    # nothing measured on this robot: the same learner's finished runs on another robot of the folder, less 25% (the
    # update's cost, which dominates, is the robot's only through its sizes); else assume a rate slower than any
    # measured here (sb3-sac learned at 40-70 steps/s on one thread), so that a first 100k run is not started 30
    # minutes before the deadline and thrown away at it
    others = [m["env_steps_per_s"] for m in (json.loads(path.read_text()) for path in
                                             (results_root / run.results).glob("*_seed*.json"))
              if m.get("algo") == run.algo and m.get("finished") and m.get("env_steps_per_s")]
    if rates:
        rate, how = float(np.median(rates)), "the measured"
    elif others:
        rate = 0.75 * float(np.median(others))
        how = f"another robot's measured {float(np.median(others)):.0f} less 25%,"
    else:
        rate, how = UNMEASURED_STEPS_PER_S, "an assumed"
    restarts = run.algo in RESTARTS
    steps = target if restarts else target - steps_done
    needed, left = steps / rate, stop.deadline - time.time()
    margin = 1.0 if restarts else WHOLE_RUNS_MARGIN
    if needed * margin > left:
        why = (f"a {run.algo} run cannot resume, and" if restarts else
               f"--whole-runs, and {'a pack of ' + str(packed) + ': ' if packed > 1 else ''}the")
        raise RunSkipped(f"not started: {why} {steps:,} steps at {how} "
                         f"{rate:.0f} steps/s take about {needed / 3600:.2f} h; the deadline is "
                         f"{max(left, 0) / 3600:.2f} h away")


# the signals after which a worker checkpoints and exits: Ctrl-C, kill, and a closed terminal (SIGHUP, whose default
# would kill it without a checkpoint), unless SIGHUP is ignored (nohup): then a hangup must not stop the work
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM) + (
    (signal.SIGHUP,) if signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN else ())


class Stop:
    """Set by SIGINT, SIGTERM, SIGHUP or a deadline; checked after every environment step, between evaluation
    episodes, and between loading a run's checkpoint, building its trainer and restoring it (``work_on``), so that a
    worker stops within about one episode or one of those steps, not after a whole evaluation or a run's set-up."""

    def __init__(self, deadline: float | None = None):
        self.deadline, self.signalled = deadline, False

    def __call__(self) -> bool:
        """The loop's check, once after each environment step."""
        return self.requested()

    def requested(self) -> bool:
        """Whether a signal or the deadline has come: the other checks ask this, so that a Stop that counts the
        loop's asks (the tests' "stop after n steps") is still asked once per step."""
        return self.signalled or (self.deadline is not None and time.time() >= self.deadline)


def _stop_requested(stop) -> bool:
    """A check beside the loop's (between evaluation episodes, between the phases of a run's set-up): a Stop's signal
    or deadline; any other callable given as ``stop`` is asked only by the loop."""
    requested = getattr(stop, "requested", None)
    return requested is not None and requested()


def _meta(run: Run, trainer, rows, wall: float, uid: str, target: int, resumes: list, cpu: float = 0.0) -> dict:
    import gymnasium as gym
    import torch

    import softac

    done = trainer.step_count
    return {"env_id": run.env_id, "seed": run.seed, "algo": run.algo, "run": run.key,
            "steps_target": target, "steps_done": done, "finished": done >= target,
            "eval_every": run.eval_every, "eval_episodes": run.eval_episodes,
            "evaluation": f"deterministic action ({EVALUATION_ACTION.get(run.algo, 'tanh of the mean')}), "
                          f"mean of {run.eval_episodes} episodes" + (f", seeded as at step + {run.eval_step_offset:,}"
                                                                     if run.eval_step_offset else ""),
            **_config_meta(trainer.config), "config_overrides": run.overrides,
            "update": getattr(trainer, "update_name", run.algo),  # fused or reference (SAC's gradient step)
            **({"bug": run.bug} if run.bug else {}),  # chapter 9: the planted bug, named where the results are read
            "softac_version": softac.__version__, "torch": torch.__version__, "gymnasium": gym.__version__,
            "mujoco": _package_version("mujoco"),  # the physics: a chaotic robot replays only on the same version
            "threads": torch.get_num_threads(), "cpu": _cpu_name(), "host": platform.node(),
            "wall_time_s": round(wall, 1),  # a continuation's steps/s: its own (its source's steps were the source's)
            "env_steps_per_s": round((done - run.start_steps) / wall, 1) if wall else None,
            "cpu_time_s": round(cpu, 1), "core_hours": round(cpu / 3600, 3),  # CPU time: fair under contention
            "checkpoint_every": run.checkpoint_every, "resume": "none (restarts)" if run.algo in RESTARTS else
            "exact" if all(r == "exact" for r in resumes if not r.startswith("continued from")) else
            "approximate (the environment's state could not be captured; resumed with a fresh episode)",
            "resumes": resumes, "run_uid": uid,
            **({"start_from": {"run": run.start_from, "steps": run.start_steps, "relabel": run.relabel}}
               if run.start_from else {}),
            **({"info_keys": list(run.info_keys)} if run.info_keys else {}),
            **getattr(trainer, "extra_meta", dict)(),  # what a learner measures of itself (chapter 7's policy lag)
            **({"diagnostics": _diagnostics_meta(run)} if any(getattr(run, o) for o in DIAGNOSTICS) else {}),
            "command": f"softac runs work --only '{run.key}'"}


def _diagnostics_meta(run: Run) -> dict:
    """What the diagnostic columns of the run's rows are (softac.lab.diagnostics)."""
    described = {}
    if run.dashboard:
        from softac.lab import dashboard

        described["dashboard"] = (
            f"chapter 9's columns ({', '.join(dashboard.COLUMNS)}), softac.lab.dashboard: the window's updates "
            f"counted and averaged since the last evaluation (or the resume); a probe batch of {dashboard.PROBE_BATCH} "
            f"buffer rows drawn with generator seed + {dashboard.PROBE_SEED:,} + step; {dashboard.EPISODES} sampled "
            f"episodes (env seeds seed + {dashboard.EPISODE_SEED:,} + step + episode) for the soft Monte-Carlo return "
            "at the temperature the updates used; entropy, saturation and log-std from the actor's outputs")
    if run.measure_overestimation:
        described["measure_overestimation"] = (
            f"{run.eval_episodes} episodes of the policy the critic estimates (SAC: sampled; DDPG, TD3: the actor), "
            f"env seeds seed + {OVERESTIMATION_SEED:,} + step + episode; q_estimate: the online critic's min over its "
            "ensemble at (s_t, a_t); mc_return: the discounted return from it; soft_mc_return: with the entropy "
            "bonus -alpha log pi (normalised units) of every later action; bias: q_estimate minus soft_mc_return "
            "(DDPG, TD3: minus mc_return); means over the states at least the tail horizon before the time limit, "
            "in every episode however it ended (mc_states of them)")
    if run.eval_stochastic:
        described["eval_stochastic"] = (
            f"{run.eval_episodes} episodes with sampled actions from the deterministic evaluation's initial states "
            f"(env seeds seed + 10,000 + step + episode), noise seeded seed + {STOCHASTIC_NOISE_SEED:,} + step; "
            "return_stochastic_mean, return_stochastic_std")
    return described


def diagnostic_columns(run: Run, agent, env, step: int) -> dict:
    """The extra columns of one evaluation row that the run's diagnostic options ask for ({} if none)."""
    from softac.lab import diagnostics

    columns = {}
    if run.eval_stochastic:
        returns = diagnostics.evaluate_stochastic(agent, env, run.eval_episodes,
                                                  seed=run.seed + 10_000 + step + run.eval_step_offset,
                                                  noise_seed=run.seed + STOCHASTIC_NOISE_SEED + step)
        columns |= {"return_stochastic_mean": round(float(returns.mean()), 2),
                    "return_stochastic_std": round(float(returns.std()), 2)}
    if run.measure_overestimation:
        columns |= diagnostics.overestimation(agent, env, run.eval_episodes,
                                              seed=run.seed + OVERESTIMATION_SEED + step).columns()
    return columns


def _config_meta(config) -> dict:
    """The run's whole config: under "sac_config" for SAC's (as every SAC result has it), else under "config"
    with its class's name."""
    if type(config).__name__ == "SACConfig":
        return {"sac_config": asdict(config)}
    return {"config": asdict(config), "config_class": type(config).__name__}


def work_on(run: Run, target: int, stop: Stop, results_root: Path = DEFAULT_RESULTS, root: Path | None = None,
            report=None, milestones=()) -> dict:
    """Train ``run`` from its newest good checkpoint up to ``target`` steps (or until ``stop()``), checkpointing
    every ``run.checkpoint_every`` steps and when stopped; publish its results at every checkpoint.
    ``milestones``: step counts that experiments end at, whose evaluation a stop must not cut (nor the target's).
    The caller holds the run's lock. Returns the metadata of the last checkpoint (the saved one, if stopped first)."""
    files = RunFiles(run, root)
    config = ALGORITHMS[run.algo].config_class().from_dict(run.overrides)
    restarts = run.algo in RESTARTS  # no checkpoints: starts at step 0, and what an earlier attempt did is dropped
    if restarts:
        _check_time_to_finish(run, target, stop, results_root)
    saved = None if restarts else files.load()
    if _stop_requested(stop):  # stopped while a large checkpoint loaded: build nothing
        return _unstarted_meta(run, target, saved)
    continued = saved is None and bool(run.start_from)  # a continuation's first start: from its source's checkpoint
    trainer = _continuation(run, config, root) if continued else ALGORITHMS[run.algo](run, config)
    try:
        if _stop_requested(stop):  # stopped while the trainer was built: no step, so nothing to checkpoint
            return _unstarted_meta(run, target, saved)
        return _train(run, target, stop, results_root, files, config, trainer, saved, continued, report, milestones)
    finally:
        close = getattr(trainer, "close", None)  # a learner with processes of its own (chapter 7's sampler)
        if close is not None:
            close()


def _continuation(run: Run, config, root: Path | None):
    """A continuation's Trainer: its source run's checkpoint at ``run.start_steps`` on ``run.env_id``, every stored
    reward recomputed under that environment's reward if ``run.relabel`` (eq. relabel), else kept as stored."""
    from softac.checkpoint import latest_good
    from softac.robot.relabel import checkpoint_config, continue_with_reward, trainer_from_checkpoint

    results, name = run.start_from.split("/", 1)  # "<results>/<env id>_seed<seed>"; results has no "/"
    source_env = name.rsplit("_seed", 1)[0]
    source = RunFiles(replace(run, results=results, env_id=source_env, start_from=""), root)
    # read only (not RunFiles.load, which renames bad checkpoints): the source is another run, whose lock we do not
    # hold, and its sibling continuations may be reading it at the same moment
    found = latest_good(source.checkpoints())
    meta = json.loads(found[1]["meta"]) if found is not None else {}
    if found is None or meta.get("steps_done") != run.start_steps:
        held = "no checkpoint" if found is None else f"a checkpoint at {meta.get('steps_done'):,} steps"
        raise RunSkipped(f"it starts from {run.start_from} at {run.start_steps:,} steps, and {source.folder} holds "
                         f"{held} (finish that run on this machine first)")
    state = found[1]["trainer"]
    if checkpoint_config(state) != config:
        raise PlanError(f"{run.key}: the checkpoint of {run.start_from} was made with another config "
                        f"({checkpoint_config(state)}) than the plan's ({config})")
    # the source as the plan defines it (the buffer's info keys above all: the continuation's resumes build its
    # buffer with the plan's, and a checkpoint without them would leave their values unknown, nan, silently)
    expected = {"algo": run.algo, "env_id": source_env, "seed": run.seed, "config": run.overrides,
                "info_keys": list(run.info_keys) or None}
    made = {key: meta.get("fingerprint", {}).get(key) for key in expected}
    if made != expected:
        raise PlanError(f"{run.key}: the checkpoint of {run.start_from} in {source.folder} was made by a different "
                        f"definition ({made}) than the plan's ({expected}); rerun that run")
    if run.relabel:
        return continue_with_reward(state, run.env_id, seed=run.seed, capacity=run.steps)
    return trainer_from_checkpoint(state, run.env_id, seed=run.seed, capacity=run.steps)


def _unstarted_meta(run: Run, target: int, saved) -> dict:
    """What ``work_on`` returns for a run stopped before its trainer took a step: its checkpoint's metadata as it
    stands (or step 0), and nothing written."""
    if saved is not None:
        return saved[2]
    return {"run": run.key, "steps_target": target, "steps_done": 0, "finished": False}


def _train(run: Run, target: int, stop: Stop, results_root: Path, files: RunFiles, config, trainer, saved,
           continued: bool, report, milestones=()) -> dict:
    """work_on's body, with the trainer made: resume it, train, evaluate, checkpoint and publish."""
    if saved is not None:
        _check_fingerprint(run, files, saved)
        trainer.load_state_dict(saved[0])
    lane = _Lane(run, target, files, config, results_root, trainer, saved, continued, milestones=milestones)
    _loop(trainer, [lane], target, stop, report)
    return lane.meta


def _check_fingerprint(run: Run, files: RunFiles, saved):
    if saved[2].get("fingerprint") != run.fingerprint():
        raise PlanError(f"{run.key}: its checkpoint in {files.folder} was made by a different definition "
                        f"({saved[2].get('fingerprint')}); restore the plan, or delete that folder to start over")


def _loop(trainer, lanes: list["_Lane"], target: int, stop: Stop, report):
    """Step ``trainer`` to ``target`` (or until ``stop()``); each lane (a run the trainer advances) evaluates and
    checkpoints on its schedule, and once more where the loop ends, so that nothing done is lost."""
    from softac.train import BadEnvironmentOutput

    for lane in lanes:
        lane.start(stop)
    while trainer.step_count < target and not stop():
        try:
            trainer.step()
        except BadEnvironmentOutput as err:
            if not getattr(trainer, "env_broken", False):  # a learner that cannot say its state is the last good one
                raise
            # softac's Trainer undid the bad step: checkpoint and publish the last good one, then fail as before
            fresh = lanes[0].last_saved != trainer.step_count
            for lane in lanes:
                lane.finish()
            resume = ("without the environment's state, so the next `softac runs work` resumes it in a fresh episode"
                      if fresh else "by its checkpoint made there before, which resumes it exactly (and meets this "
                      "output again)")
            raise type(err)(f"{err}; the run is kept at step {trainer.step_count:,} {resume}") from None
        for lane in lanes:
            lane.after_step(stop)
        if report is not None:
            rows = lanes[0].rows
            report(trainer.step_count, target, rows[-1]["return_mean"] if rows else None)
    for lane in lanes:
        lane.finish()


class _Lane:
    """One run's bookkeeping in the queue's loop: its evaluation rows, clocks, checkpoints and publishing.
    ``learner`` has Trainer's interface (step_count, config, agent, state_dict(), exact_resume, episodes); a packed
    run's is its view of the multi-seed trainer (``_PackedLearner``), whose process CPU time ``share`` of the lanes
    divide equally."""

    def __init__(self, run: Run, target: int, files: RunFiles, config, results_root: Path, learner, saved,
                 continued: bool = False, share: int = 1, milestones=()):
        from softac.envs import make_env

        self.run, self.target, self.files, self.config, self.results_root = run, target, files, config, results_root
        self.learner, self.share, self.continued, self.meta = learner, share, continued, None
        self.resumed, self.milestones = saved is not None, frozenset(milestones)
        self.rows, self.wall_before, self.cpu_before, self.uid, self.resumes = [], 0.0, 0.0, uuid.uuid4().hex, []
        if continued:
            self.resumes = [f"continued from {run.start_from} at {run.start_steps:,} steps"
                            f"{', rewards relabelled' if run.relabel else ', rewards as stored'}"]
        if saved is not None:
            _, self.rows, meta = saved
            self.wall_before, self.uid, resumes = meta["wall_time_s"], meta["run_uid"], meta["resumes"]
            self.cpu_before = meta.get("cpu_time_s", self.wall_before)
            self.resumes = resumes + ["exact" if learner.exact_resume else "approximate"]
        # the step of the newest checkpoint on disk: a stop before any new step must not rewrite that file in place
        # (a kill between its two renames would leave it with the old checksum, and it may be the only one)
        self.last_saved = learner.step_count if saved is not None else None
        self.eval_env = make_env(run.env_id)
        self.dashboard = None
        if run.dashboard:  # after any planted bug and the resume: it wraps the update the trainer calls now
            from softac.lab.dashboard import Dashboard

            self.dashboard = Dashboard(learner, seed=run.seed)

    def cpu_time(self) -> float:
        """This run's share of the process's CPU time (one thread per worker), with a learner's own processes'
        (chapter 7's sampler)."""
        extra = getattr(self.learner, "extra_cpu_time_s", lambda: 0.0)()
        return time.process_time() / self.share + extra

    def start(self, stop: Stop | None = None):
        self.clock_start, self.cpu_start = time.perf_counter(), self.cpu_time()
        step = self.learner.step_count
        self.last = {"step": step, "time": self.clock_start, "cpu": self.cpu_start}
        # where a continuation starts (the source's policy under this run's environment), and a step whose evaluation
        # a stop cut short before its checkpoint: evaluated now, before the next step, as a run that never stopped did
        owed = step % self.run.eval_every == 0 or (bool(self.run.start_from) and step == self.run.start_steps)
        if self.continued or (self.resumed and step > 0 and owed and not (self.rows and self.rows[-1]["step"] == step)):
            self._evaluate(step, stop)

    def _evaluate(self, step: int, stop: Stop | None) -> bool:
        """Append ``step``'s evaluation row, unless ``stop`` ends it first (then False, and no row). The evaluation
        where an experiment ends is never cut: a checkpoint there counts as that experiment's finished run."""
        uncut = step >= self.target or step in self.milestones
        row = self.evaluation_row(step, None if uncut else stop)
        if row is None:
            return False
        self.rows.append(row)
        return True

    def evaluation_row(self, step: int, stop: Stop | None = None) -> dict | None:
        """The evaluation at ``step``: ``run.eval_episodes`` deterministic episodes, one evaluate() each (episode e
        seeded seed + 10,000 + step + eval_step_offset + e, as one call for them all seeds them), then the diagnostics. None if ``stop()``
        turns true between two episodes, or before the diagnostics (each of which runs to its end)."""
        from softac.train import evaluate

        run, agent = self.run, self.learner.agent
        successes = []  # an env with a success criterion (the biped) reports info["success"] at an episode's end
        returns = []
        for episode in range(run.eval_episodes):
            if _stop_requested(stop):
                return None
            returns += list(evaluate(agent, self.eval_env, 1, seed=run.seed + 10_000 + step + run.eval_step_offset + episode,
                                     successes=successes))
        returns = np.array(returns)
        if any(getattr(run, option) for option in DIAGNOSTICS) and _stop_requested(stop):
            return None
        success = {"success_rate": round(100.0 * float(np.mean(successes)), 1)} if successes else {}
        return {"step": step, "return_mean": round(float(returns.mean()), 2),
                "return_std": round(float(returns.std()), 2), "return_min": round(float(returns.min()), 2),
                "return_max": round(float(returns.max()), 2),
                "wall_time_s": round(self.wall_before + time.perf_counter() - self.clock_start, 1),
                "alpha": round(float(getattr(agent, "alpha", float("nan"))), 5),
                **success, **diagnostic_columns(run, agent, self.eval_env, step),
                **(self.dashboard(step, self.eval_env) if self.dashboard is not None else {})}

    def after_step(self, stop: Stop | None = None):
        step = self.learner.step_count
        if step % self.run.eval_every == 0 and not self._evaluate(step, stop):
            return  # stopped midway: no row and no checkpoint here; finish() checkpoints, the resume evaluates (start)
        if step % self.run.checkpoint_every == 0 and step < self.target:
            self.checkpoint()

    def finish(self):
        if self.learner.step_count == 0:  # stopped before its first step: nothing to keep, no step-0 checkpoint
            self.meta = self.current_meta(time.perf_counter(), self.cpu_time())
        elif self.meta is None or self.meta["steps_done"] != self.learner.step_count or self.learner.step_count >= self.target:
            self.checkpoint()  # at the target, or where the stop found us: nothing done is lost

    def current_meta(self, now: float, cpu_now: float) -> dict:
        wall = self.wall_before + now - self.clock_start
        meta = _meta(self.run, self.learner, self.rows, wall, self.uid, self.target, self.resumes,
                     self.cpu_before + cpu_now - self.cpu_start)
        meta["fingerprint"] = self.run.fingerprint()
        return meta

    def checkpoint(self) -> dict:
        run, learner, last = self.run, self.learner, self.last
        now, cpu_now = time.perf_counter(), self.cpu_time()
        meta = self.current_meta(now, cpu_now)
        learning_from = getattr(self.config, "random_steps", 0)  # PPO learns from its first rollout
        if last["step"] >= learning_from and learner.step_count > last["step"]:  # a learning-phase rate
            meta["learning_steps_per_s"] = round((learner.step_count - last["step"]) / (now - last["time"]), 1)
            meta["learning_steps_per_cpu_s"] = round((learner.step_count - last["step"]) / (cpu_now - last["cpu"]), 1)
        last.update(step=learner.step_count, time=now, cpu=cpu_now)
        if run.algo not in RESTARTS and learner.step_count != self.last_saved:
            self.files.save(learner.state_dict(), self.rows, meta)
            self.last_saved = learner.step_count
        actor = (_exported_actor(learner.agent.state_dict(), learner.step_count)
                 if run.export_actor and meta["finished"] else None)
        publish(run, self.rows, {k: v for k, v in meta.items() if k != "fingerprint"}, self.results_root, actor,
                _episode_rows(learner.episodes) if run.log_episodes else None)
        self.meta = meta
        return meta


# ---------------------------------------------------------------------------------------------- packing
def pack_key(run: Run) -> tuple | None:
    """What runs packed into one process must share (all but the seed), or None for a run that cannot be packed:
    softac.lab.multiseed trains SAC with the fused update (any exploration noise: white, OU, pink), from its own start
    (no continuation) and without info values in its buffer."""
    if run.algo != "sac" or run.info_keys or run.start_from or run.bug or run.dashboard:
        return None
    if run.overrides.get("fused_update", True) is False:
        return None
    return (run.env_id, run.config, run.eval_every, run.eval_episodes, run.checkpoint_every, run.steps,
            run.export_actor, run.log_episodes, run.eval_step_offset, *(getattr(run, option) for option in DIAGNOSTICS))


class _PackedLearner:
    """Learner i of a MultiSeedTrainer as the queue's loop sees one run: Trainer's interface, its checkpoint an
    ordinary Trainer checkpoint (``trainer_state_dict(i)``), so that the run resumes packed or alone alike."""

    update_name = "fused"

    def __init__(self, trainer, i: int, keys: list[str]):
        self.trainer, self.i, self.keys = trainer, i, keys

    @property
    def step_count(self) -> int:
        return self.trainer.step_count

    @property
    def config(self):
        return self.trainer.config

    @property
    def exact_resume(self) -> bool:
        return self.trainer.exact_resume

    @property
    def agent(self):  # an ordinary SAC copy of learner i (evaluation, export): made when asked for
        return self.trainer.agent.learner(self.i)

    @property
    def episodes(self) -> list[dict]:
        return self.trainer.episodes[self.i]

    def state_dict(self) -> dict:
        return self.trainer.trainer_state_dict(self.i)

    def extra_meta(self) -> dict:
        return {"packed_with": [key for key in self.keys if key != self.keys[self.i]]}


def work_on_pack(runs: list[Run], target: int, stop: Stop, results_root: Path = DEFAULT_RESULTS,
                 root: Path | None = None, report=None, milestones=()) -> list[dict]:
    """Train runs that differ only in their seed (one ``pack_key``) in one process, as one
    ``softac.lab.multiseed.MultiSeedTrainer``, from their checkpoints (all at one step count) or from the start. Each
    run keeps its own checkpoints and results, exactly those it would have alone: on the CPU at one thread learner
    i's arithmetic is the single Trainer's bit for bit (tests/test_runs_pack.py), so a packed run may later resume
    alone and the other way round. The caller holds every run's lock. Returns each run's last metadata."""
    from softac.lab.multiseed import MultiSeedTrainer
    from softac.sac import SACConfig

    groups = {pack_key(run) for run in runs}
    if len(groups) != 1 or None in groups or len({run.seed for run in runs}) != len(runs):
        raise ValueError(f"runs packed together must differ only in their seeds: {[run.key for run in runs]}")
    files = [RunFiles(run, root) for run in runs]
    saved = []
    for f, run in zip(files, runs):
        if _stop_requested(stop):  # stopped while checkpoints loaded: build nothing
            return [_unstarted_meta(r, target, state) for r, state in zip(runs, saved + [None] * len(runs))]
        saved.append(f.load())
    if any(s is None for s in saved) and any(s is not None for s in saved):
        raise ValueError("packed runs start together from step 0 or resume together from checkpoints")
    for run, f, state in zip(runs, files, saved):
        if state is not None:
            _check_fingerprint(run, f, state)
    config = SACConfig.from_dict(runs[0].overrides)
    trainer = MultiSeedTrainer(runs[0].env_id, [run.seed for run in runs], config, capacity=runs[0].steps)
    if _stop_requested(stop):  # stopped while the trainer was built
        return [_unstarted_meta(run, target, state) for run, state in zip(runs, saved)]
    if saved[0] is not None:  # refuses checkpoints at different step counts or begun with SAC.update
        trainer.load_trainer_state_dicts([state[0] for state in saved])
    keys = [run.key for run in runs]
    lanes = [_Lane(run, target, f, config, results_root, _PackedLearner(trainer, i, keys), state, share=len(runs),
                   milestones=milestones)
             for i, (run, f, state) in enumerate(zip(runs, files, saved))]
    _loop(trainer, lanes, target, stop, report)
    return [lane.meta for lane in lanes]


def _episode_rows(episodes: list[dict]) -> list[dict]:
    """The training episodes as CSV rows with one set of columns (success only where the env reports it)."""
    columns = ["step", "return", "length", "terminated"] + (["success"] if any("success" in e for e in episodes) else [])
    return [{c: round(e[c], 3) if c == "return" else e.get(c, "") for c in columns} for e in episodes]


def _exported_actor(agent_state: dict, steps: int) -> dict:
    """The small file the chapters' pictures load with ``SAC.load_actor`` (``baselines.load_policy`` for another
    learner, by its "algo"): config, bounds and actor weights, and the environment steps it was trained for (one
    file per run: a run that an experiment extends replaces its earlier actor)."""
    return {**{k: agent_state[k] for k in ("algo", "config", "obs_dim", "action_low", "action_high", "actor")
               if k in agent_state}, "steps_done": int(steps)}


def publish_pending(plan: Plan, root: Path | None = None) -> list[str]:
    """Publish every run whose checkpoint is further along than its published results: a worker killed between
    its checkpoint and its publish, or a Ray driver stopped before publishing what its tasks did. Without this,
    such a run counts as finished (its checkpoint says so) and is never published. Returns the runs' keys."""
    published_now = []
    for run in plan.runs.values():
        files = RunFiles(run, root)
        published = published_meta(run, plan.results_root)
        try:
            local = files.progress()
        except DamagedProgressError:  # how far its checkpoint is, only the checkpoint says (load rewrites the file)
            local = {"steps_done": math.inf}
        if local is None or (published is not None and published.get("steps_done", 0) >= local["steps_done"]):
            continue
        lock = files.lock()
        if lock is None:
            continue  # a worker holds it, and publishes at its next checkpoint
        try:
            saved = files.load()
            if saved is None or saved[2].get("fingerprint") != run.fingerprint():
                continue
            trainer_state, rows, meta = saved
            actor = (_exported_actor(trainer_state["agent"], meta["steps_done"])
                     if run.export_actor and meta["finished"] else None)
            if publish(run, rows, meta_without_fingerprint(meta), plan.results_root, actor):
                published_now.append(run.key)
        finally:
            lock.close()
    return published_now


# ---------------------------------------------------------------------------------------------- status
def run_progress(run: Run, results_root: Path = DEFAULT_RESULTS, root: Path | None = None) -> dict:
    """Steps done, wall time, steps/s and last evaluation of a run, from its checkpoint folder, or else
    from its published results (a run measured before the queue, whose checkpoint is not on this machine).
    A damaged progress.json counts as none, its message under "damaged" (the status table shows it)."""
    files, damaged = RunFiles(run, root), None
    try:
        local = files.progress()
    except DamagedProgressError as err:
        local, damaged = None, str(err)
    published = published_meta(run, results_root)
    # the further along of the two: a run restarted from 0 (its old results had no checkpoint) keeps its published
    # results until it catches up, and until then they are what the run has done
    source = local if local is not None else published
    if local is not None and published is not None and published.get("steps_done", 0) > local.get("steps_done", 0):
        source = published
    if source is None:
        return {"steps_done": 0, "wall_time_s": 0.0, "cpu_time_s": 0.0, "steps_per_s": None, "last_return": None,
                "checkpoint": False, "checkpoint_steps": None, "returns": [], "damaged": damaged}
    rows_file = results_root / f"{run.key}.csv"
    returns = [(int(float(row["step"])), float(row["return_mean"])) for row in csv.DictReader(rows_file.open())
               ] if rows_file.exists() else []
    last = returns[-1][1] if returns else None
    done = int(source.get("steps_done", 0))
    wall = float(source.get("wall_time_s") or 0.0)
    cpu = float(source.get("cpu_time_s") or wall)  # runs from before the queue: 1 thread, wall time
    own = done - run.start_steps if run.start_from and done else done  # a continuation's steps, not its source's
    rate = source.get("learning_steps_per_cpu_s") or (own / cpu if cpu and own > 10_000 else None)
    return {"steps_done": done, "wall_time_s": wall, "cpu_time_s": cpu, "steps_per_s": rate,
            "last_return": last, "checkpoint": local is not None,
            "checkpoint_steps": int(local.get("steps_done", 0)) if local is not None else None,
            "returns": returns, "damaged": damaged}  # returns: (step, mean)


def _waiting(run: Run, progress: dict[str, dict]) -> bool:
    """A continuation not yet started whose source run has not reached the checkpoint it starts from."""
    return bool(run.start_from) and progress[run.key]["steps_done"] == 0 and (
        progress[run.start_from]["steps_done"] < run.start_steps)


def _order(plan: Plan, progress: dict[str, dict]) -> list[Item]:
    """Unfinished items: partly done runs first, then by priority, then in plan order. A run resting exactly at
    an earlier experiment's step count (a finished 100k run that a 300k experiment extends) is not partly done."""
    position = {id(item): i for i, item in enumerate(plan.items)}
    todo = [item for item in plan.items if progress[item.run.key]["steps_done"] < item.steps
            and not _waiting(item.run, progress)]
    milestones: dict[str, set] = {}
    for item in plan.items:
        milestones.setdefault(item.run.key, set()).add(item.steps)

    def key(item):
        p = progress[item.run.key]
        partly = p["checkpoint"] and p["steps_done"] > 0 and p["steps_done"] not in milestones[item.run.key]
        return (not partly, item.priority, position[id(item)])

    return sorted(todo, key=key)


def status_table(plan: Plan, root: Path | None = None) -> str:
    progress = {key: run_progress(run, plan.results_root, root) for key, run in plan.runs.items()}
    costs: dict[tuple[str, str], list[float]] = {}  # (algo, env) -> measured CPU-seconds per step
    for key, run in plan.runs.items():
        if progress[key]["steps_per_s"]:
            costs.setdefault((run.algo, run.env_id), []).append(1.0 / progress[key]["steps_per_s"])
    name_width = max([22] + [len(item.experiment) for item in plan.items])
    run_width = max([34] + [len(item.run.key) for item in plan.items])
    header = (f"{'experiment':<{name_width}} {'run':<{run_width}} {'steps done / target':>21} {'state':<9} "
              f"{'last eval':>10} {'core-h':>7} {'left':>7}")
    lines, totals = [header, "-" * len(header)], {}
    for item in plan.items:
        p = progress[item.run.key]
        done = min(p["steps_done"], item.steps)
        finished = p["steps_done"] >= item.steps
        cost, guess = price_per_step(item.run.algo, item.run.env_id,
                                     1.0 / p["steps_per_s"] if p["steps_per_s"] else None, costs)
        rate = 1.0 / cost if cost else None
        spent = p["cpu_time_s"] * done / p["steps_done"] / 3600 if p["steps_done"] else 0.0
        begins = item.run.start_steps if item.run.start_from else 0  # a continuation trains from its source's steps
        left = (item.steps - max(done, begins)) / rate / 3600 if rate else float("nan")
        state = "finished" if finished else ("partial" if done else "waiting" if _waiting(item.run, progress)
                                             else "to do")
        if not finished and done and not p["checkpoint"]:
            state = "restart"  # results measured, but no checkpoint on this machine to continue from
            left = item.steps / rate / 3600 if rate else float("nan")
        elif not finished and p["checkpoint"] and p["checkpoint_steps"] < done:
            # results measured further along (on another machine) than the checkpoint here, which the run
            # continues from: what is left counts from the checkpoint
            state = "restart"
            left = (item.steps - max(p["checkpoint_steps"], begins)) / rate / 3600 if rate else float("nan")
        if not finished and p["damaged"]:
            state = "damaged"  # its progress.json; how far its checkpoints are is unknown until one is loaded
        if finished:
            left = 0.0
        elif RunFiles(item.run, root).busy():
            state = "running"
        # the last evaluation within this item's steps: a 100k experiment's row must not show a shared run's 250k
        within = [mean for step, mean in p.get("returns", []) if step <= item.steps]
        last = f"{within[-1]:,.0f}" if within and done else ""
        lines.append(f"{item.experiment:<{name_width}} {item.run.key:<{run_width}} {done:>10,} / {item.steps:>8,} {state:<9} {last:>10} "
                     f"{spent:>7.2f} {('~' if guess else '') + f'{left:.2f}':>7}")
        chapter = totals.setdefault(item.chapter, {"finished": 0, "count": 0, "runs": {}})
        chapter["finished"] += finished
        chapter["count"] += 1
        run_total = chapter["runs"].setdefault(item.run.key, [0.0, 0.0])  # a run shared by two items counts once
        run_total[0] = max(run_total[0], spent)
        # nan (no steps/s measured anywhere yet) stays nan, so the chapter's total is not a misleading 0.0
        run_total[1] = math.nan if math.isnan(left) or math.isnan(run_total[1]) else max(run_total[1], left)
    lines.append("")
    for chapter, t in sorted(totals.items()):
        spent, left = (sum(v[i] for v in t["runs"].values()) for i in (0, 1))
        distinct = f" ({len(t['runs'])} distinct)" if len(t["runs"]) != t["count"] else ""
        lines.append(f"chapter {chapter}: {t['finished']} of {t['count']} runs finished{distinct}, {spent:.1f} core-hours "
                     "spent, " + (f"about {left:.1f} core-hours left" if not math.isnan(left) else
                                  "core-hours left unknown (no steps/s measured yet)"))
    for p in progress.values():  # one line each, after the table: the other runs' rows are unaffected
        if p["damaged"]:
            lines.append(f"{p['damaged']}; the next `softac runs work` rewrites it from the run's newest good checkpoint")
    lines.append(f"checkpoints: {root or runs_dir()}  (core-hours: CPU time of 1-thread workers; left: from steps per CPU-second; '~': other runs' rate)")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- workers
def _progress_printer(job: int, key: str, interactive: bool):
    if interactive:
        from tqdm.auto import tqdm

        bar = tqdm(total=None, position=job, desc=f"[{job}] {key}", unit="step", leave=True, mininterval=1.0)

        def report(step, target, last):
            bar.total = target
            bar.n = step
            if last is not None:
                bar.set_postfix(eval=f"{last:,.0f}", refresh=False)
            bar.refresh() if step % 200 == 0 else None
        report.close = bar.close
        return report
    started, last_print = time.time(), [time.time()]

    def report(step, target, last):
        now = time.time()
        if now - last_print[0] >= 60 or step == target:
            last_print[0] = now
            print(f"[job {job}] {key}: {step:,}/{target:,} steps, last eval {last if last is not None else '-'}, "
                  f"{(now - started) / 60:.0f} min in this job", flush=True)
    report.close = lambda: None
    return report


def _pack_companions(item: Item, todo: list[Item], pack: int, root: Path | None) -> list[tuple[Item, object]]:
    """Up to pack - 1 more runs for ``item``'s process, each locked: unfinished, of its pack_key and target, at
    the same step count in their checkpoints (0: none yet), begun with the fused update. Returns (item, lock)s."""
    key = pack_key(item.run)
    if pack < 2 or key is None:
        return []

    def start_step(run):  # where the run would start; None: it cannot join (begun with SAC.update)
        try:
            local = RunFiles(run, root).progress()
        except DamagedProgressError:
            return None  # unknown until its checkpoint is loaded
        if local is None:
            return 0
        return local["steps_done"] if local.get("update", "reference") == "fused" else None

    first = start_step(item.run)
    if first is None:
        return []
    companions = []
    for other in todo:
        if len(companions) == pack - 1:
            break
        if (other.run.key == item.run.key or other.steps != item.steps or pack_key(other.run) != key
                or any(c.run.seed == other.run.seed for c, _ in companions) or start_step(other.run) != first):
            continue
        lock = RunFiles(other.run, root).lock()
        if lock is not None:
            if start_step(other.run) == first:  # it may have moved while we looked
                companions.append((other, lock))
            else:
                lock.close()
    return companions


def _steps_done(run: Run, root: Path | None) -> int:
    """Where a run would start: its checkpoint's step count, a continuation's source step count, else 0."""
    try:
        local = RunFiles(run, root).progress()
    except DamagedProgressError:
        local = None  # unknown until its checkpoint is loaded: counted as not begun (errs towards not starting)
    if local is not None:
        return local["steps_done"]
    return run.start_steps if run.start_from else 0


def _fit_pack(item: Item, companions: list, stop: Stop, results_root: Path, root: Path | None) -> list:
    """Under ``--whole-runs``: the companions with which ``item`` finishes before the deadline, the last ones
    dropped (their locks closed) until the pack fits; a smaller pack finishes sooner. RunSkipped if even ``item``
    alone would not (each packed run is at ``item``'s step count)."""
    steps_done = _steps_done(item.run, root)
    while True:
        try:
            _check_time_to_finish(item.run, item.steps, stop, results_root, steps_done, packed=1 + len(companions))
            return companions
        except RunSkipped:
            if not companions:
                raise
            companions.pop()[1].close()


def worker(plan_path: str, job: int, deadline: float | None, only: str | None, results_root: str | None,
           root: str | None, interactive: bool, pack: int = 1, whole_runs: bool = False):
    """One worker process: take the first unfinished, unlocked run; work on it (with up to ``pack`` - 1 more runs
    that differ from it only in the seed, in one process: ``work_on_pack``); repeat until none is left. With
    ``whole_runs``, a run (or pack) that the deadline would cut short is not started: the worker takes the next
    that fits (a stopped run's checkpoint stays on this machine, and the next session may get another)."""
    import torch

    torch.set_num_threads(1)
    stop = Stop(deadline)

    def on_signal(signum, frame):
        stop.signalled = True

    for signum in _STOP_SIGNALS:
        signal.signal(signum, on_signal)
    plan = load_plan(plan_path, results_root)
    root_path = Path(root) if root else None
    tried_and_failed: set[str] = set()
    failed = False
    while not stop():
        progress = {key: run_progress(run, plan.results_root, root_path) for key, run in plan.runs.items()}
        todo = [item for item in _order(plan, progress) if not only or re.search(only, item.run.key)
                or re.search(only, item.experiment)]
        todo = [item for item in todo if item.run.key not in tried_and_failed]
        for item in todo:
            lock = RunFiles(item.run, root_path).lock()
            if lock is None:
                continue
            companions = []
            try:
                if run_progress(item.run, plan.results_root, root_path)["steps_done"] >= item.steps:
                    break  # another worker finished it while we looked
                companions = _pack_companions(item, todo, pack, root_path)
                if whole_runs:
                    companions = _fit_pack(item, companions, stop, plan.results_root, root_path)
                packed = [item] + [other for other, _ in companions]
                label = item.run.key + (f" (+ {len(companions)} packed: seeds "
                                        f"{', '.join(str(o.run.seed) for o in packed)})" if companions else "")
                report = _progress_printer(job, label, interactive)
                # the steps experiments end at: a stop may cut any evaluation but theirs (_Lane._evaluate)
                milestones = {other.steps for other in plan.items if other.run.key == item.run.key}
                try:
                    if companions:
                        metas = work_on_pack([o.run for o in packed], item.steps, stop, plan.results_root,
                                             root_path, report, milestones)
                    else:
                        metas = [work_on(item.run, item.steps, stop, plan.results_root, root_path, report,
                                         milestones)]
                finally:
                    report.close()
                if not interactive:
                    kept = "cannot resume: restarts from 0" if item.run.algo in RESTARTS else "checkpointed"
                    for meta in metas:
                        print(f"[job {job}] {meta['run']}: {'finished' if meta['finished'] else 'stopped'} at "
                              f"{meta['steps_done']:,} steps ({kept})", flush=True)
            except RunSkipped as err:
                print(f"[job {job}] {item.run.key}: skipped: {err}", flush=True)
                tried_and_failed.add(item.run.key)
            except Exception as err:  # a run that fails must not stop the others; its checkpoint stays
                names = ", ".join([item.run.key] + [other.run.key for other, _ in companions])
                print(f"[job {job}] {names}: failed: {type(err).__name__}: {err}", file=sys.stderr, flush=True)
                tried_and_failed.update([item.run.key] + [other.run.key for other, _ in companions])
                failed = True
            finally:
                lock.close()
                for _, other_lock in companions:
                    other_lock.close()
            break
        else:
            break  # nothing left that this worker may take
    if failed:
        sys.exit(1)  # the others ran on, but `softac runs work` must not report success


def work(plan_path=None, jobs: int = 1, deadline: float | None = None, only: str | None = None,
         results_root=None, root=None, pack: int = 1, whole_runs: bool = False) -> int:
    """Run ``jobs`` worker processes (one thread each) until the queue is empty or the deadline passes; each packs
    up to ``pack`` runs that differ only in their seed into its process (``work_on_pack``). ``whole_runs``: start
    only what finishes before the deadline (``worker``)."""
    import multiprocessing as mp

    plan = load_plan(plan_path, results_root)  # a bad plan fails here, before any process starts
    publish_pending(plan, Path(root) if root else None)
    context = mp.get_context("spawn")
    interactive = sys.stderr.isatty()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args = (str(plan.path), deadline, only, str(plan.results_root), str(root) if root else None, interactive, pack,
            whole_runs)
    processes = [context.Process(target=worker, args=(args[0], job, *args[1:]), daemon=False) for job in range(jobs)]
    stopping = []

    def forward(signum, frame):
        stopping.append(signum)
        for p in processes:
            if p.pid is not None and p.is_alive():
                os.kill(p.pid, signal.SIGTERM)

    # installed before the first start: a SIGTERM while the workers start must stop them, not orphan them
    previous = {signum: signal.signal(signum, forward) for signum in _STOP_SIGNALS}
    try:
        for p in processes:
            if stopping:
                break
            p.start()
            time.sleep(1.0)  # let each worker lock its run before the next one chooses
        for p in processes:
            if p.pid is not None:
                p.join()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    # a worker killed by a signal has a negative exit code: any non-zero code is a failure, not max(-9, 0) = 0
    return 1 if any(p.exitcode for p in processes if p.pid is not None) else 0


MAX_HOURS = 24 * 366


def parse_deadline(hours: float | None, until: str | None, now: float | None = None) -> float | None:
    """An absolute time from --hours H or --until HH:MM (the next such clock time)."""
    now = time.time() if now is None else now
    if hours is not None and until is not None:
        raise ValueError("give --hours or --until, not both")
    if hours is not None:
        # nan would never pass and inf not be a clock time; a deadline over a year away is a typo (no deadline: the
        # queue runs until it is empty)
        if not (0 < hours <= MAX_HOURS):
            raise ValueError(f"--hours must be a number of hours above 0 and at most {MAX_HOURS:,} (a year), "
                             f"got {hours}")
        return now + hours * 3600
    if until is not None:
        match = re.fullmatch(r"(\d{1,2}):(\d{2})", until)
        if not match or int(match[1]) > 23 or int(match[2]) > 59:
            raise ValueError(f"--until takes a clock time HH:MM, got {until!r}")
        local = time.localtime(now)
        target = time.mktime((*local[:3], int(match[1]), int(match[2]), 0, 0, 0, -1))
        return target if target > now else target + 24 * 3600
    return None


# ---------------------------------------------------------------------------------------------- Ray
def work_ray(address: str | None, plan_path=None, deadline: float | None = None, only: str | None = None,
             results_root=None, root=None) -> list[dict]:
    """The same queue on a Ray cluster: one task (one CPU) per unfinished run, each holding the run's lock
    and checkpointing into ``$SOFTAC_RUNS``, which must be storage shared by all nodes. The driver publishes
    what each task returns into the book's results as it ends. Returns each run's metadata, or
    ``{"run", "failed"}`` for a task that raised."""
    try:
        import ray
    except ImportError:
        raise ImportError("the Ray backend needs the [scale] extra: pip install -e '.[scale]'") from None
    plan = load_plan(plan_path, results_root)
    root_path = Path(root) if root else runs_dir()
    publish_pending(plan, root_path)  # what an earlier driver's tasks did, if it stopped before publishing
    progress = {key: run_progress(run, plan.results_root, root_path) for key, run in plan.runs.items()}
    chosen: dict[str, Item] = {}
    for item in _order(plan, progress):  # one task per run, to the largest step count still needed
        if only and not (re.search(only, item.run.key) or re.search(only, item.experiment)):
            continue
        if item.run.key not in chosen or item.steps > chosen[item.run.key].steps:
            chosen.setdefault(item.run.key, item)
            if item.steps > chosen[item.run.key].steps:
                chosen[item.run.key] = Item(item.experiment, item.chapter, item.run, item.steps,
                                            chosen[item.run.key].priority)
    for key, item in list(chosen.items()):
        if item.run.algo in RESTARTS:  # decided here: a task publishes into scratch, so it sees no measured rate
            try:
                _check_time_to_finish(item.run, item.steps, Stop(deadline), plan.results_root)
            except RunSkipped as err:
                print(f"{key}: skipped: {err}", flush=True)
                del chosen[key]
    if not ray.is_initialized():
        ray.init(address=address, runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
    task = ray.remote(num_cpus=1)(_ray_task)
    milestones = {key: sorted({i.steps for i in plan.items if i.run.key == key}) for key in chosen}
    futures = {task.remote(asdict(item.run), item.steps, deadline, str(root_path), milestones[key]): key
               for key, item in chosen.items()}
    outcomes, waiting = [], list(futures)
    while waiting:  # publish each run as its task ends, not all at the end (the driver may be stopped)
        ready, waiting = ray.wait(waiting, num_returns=1)
        try:
            outcome = ray.get(ready[0])
        except ray.exceptions.RayError as err:  # one failed run must not lose the others' results
            print(f"{futures[ready[0]]}: failed: {err}", file=sys.stderr, flush=True)
            outcomes.append({"run": futures[ready[0]], "failed": str(err).strip().splitlines()[-1]})
            continue
        if outcome is not None:
            run = Run(**outcome["run"])
            publish(run, outcome["rows"], outcome["meta"], plan.results_root, outcome["actor"])
            outcomes.append(outcome["meta"])
    return outcomes


def _ray_task(run_fields: dict, target: int, deadline: float | None, root: str, milestones=()):
    import tempfile

    import torch

    torch.set_num_threads(1)
    run = Run(**run_fields)
    files = RunFiles(run, Path(root))
    lock = files.lock()
    if lock is None:
        return None  # a local worker or another task has it
    try:
        scratch = Path(tempfile.mkdtemp())  # the node may not see the book's folder: publish to scratch
        try:
            meta = work_on(run, target, Stop(deadline), scratch, Path(root), milestones=milestones)
        except RunSkipped as err:
            print(f"{run.key}: skipped: {err}", flush=True)
            return None
        stem = scratch / run.key
        if not stem.with_name(stem.name + ".csv").exists():
            return None  # the deadline came before its first step: nothing was done, nothing published
        actor_path = stem.with_name(stem.name + "_actor.pt")
        actor = torch.load(actor_path, weights_only=True) if actor_path.exists() else None
        rows = list(csv.DictReader(stem.with_name(stem.name + ".csv").open()))
        return {"run": run_fields, "rows": rows, "meta": meta_without_fingerprint(meta), "actor": actor}
    finally:
        lock.close()


def meta_without_fingerprint(meta: dict) -> dict:
    return {k: v for k, v in meta.items() if k != "fingerprint"}


# ---------------------------------------------------------------------------------------------- the CLI
def add_cli(subparsers):
    p = subparsers.add_parser("runs", help="the run queue of the book's long runs (status, work)")
    sub = p.add_subparsers(dest="runs_command", metavar="ACTION", required=True)
    s = sub.add_parser("status", help="every run in the plan: steps done, core-hours spent and left")
    s.add_argument("--plan", default=None, help="the plan file (default book/runs.toml)")
    s.add_argument("--results", default=None, help="the results folder (default book/results)")
    s.set_defaults(func=_cli_status)
    w = sub.add_parser("work", help="work through the unfinished runs; checkpoint and stop at the deadline")
    w.add_argument("--jobs", type=int, default=1, help="worker processes, one thread each (default 1)")
    w.add_argument("--hours", type=float, default=None, help="stop after this many hours")
    w.add_argument("--until", default=None, help="stop at this clock time, HH:MM")
    w.add_argument("--only", default=None, help="only runs or experiments matching this regular expression")
    w.add_argument("--pack", type=int, default=1, metavar="S",
                   help="train up to S runs that differ only in their seed in one worker process (SAC; default 1)")
    w.add_argument("--whole-runs", action="store_true",
                   help="start only runs (and packs) that the measured rate says finish before the deadline; "
                        "the others wait (a stopped run's checkpoint stays on this machine only)")
    w.add_argument("--ray", default=None, metavar="ADDRESS", help="run on a Ray cluster ('auto', or host:port)")
    w.add_argument("--plan", default=None, help="the plan file (default book/runs.toml)")
    w.add_argument("--results", default=None, help="the results folder (default book/results)")
    w.set_defaults(func=_cli_work)
    return sub  # the actions, for softac.lab.findings.add_cli's "hypotheses"


def _cli_status(args) -> int:
    print(status_table(_cli_plan(args)))
    return 0


def _cli_plan(args) -> Plan:
    from softac.errors import CLIError

    try:
        return load_plan(args.plan, args.results)
    except (PlanError, FileNotFoundError) as err:
        raise CLIError(str(err)) from None


def _cli_work(args) -> int:
    from softac.errors import CLIError

    if args.jobs < 1:
        raise CLIError(f"--jobs must be >= 1, got {args.jobs}")
    if args.pack < 1:
        raise CLIError(f"--pack must be >= 1, got {args.pack}")
    if args.pack > 1 and args.ray:
        raise CLIError("--pack is for local workers; the Ray backend runs one run per task")
    if args.whole_runs and args.ray:
        raise CLIError("--whole-runs is for local workers")
    if args.whole_runs and args.hours is None and args.until is None:
        raise CLIError("--whole-runs needs a deadline: --hours H or --until HH:MM")
    if args.only is not None:
        try:
            re.compile(args.only)  # else every worker process would die of it, each with a traceback
        except re.error as err:
            raise CLIError(f"--only {args.only!r} is not a regular expression: {err}") from None
    try:
        deadline = parse_deadline(args.hours, args.until)
    except ValueError as err:
        raise CLIError(str(err)) from None
    plan = _cli_plan(args)
    if args.ray:
        try:
            outcomes = work_ray(args.ray, plan.path, deadline, args.only, plan.results_root)
        except ImportError as err:
            raise CLIError(str(err)) from None
        for meta in outcomes:
            print(f"{meta['run']}: failed: {meta['failed']}" if "failed" in meta else
                  f"{meta['run']}: {meta['steps_done']:,} steps, {'finished' if meta['finished'] else 'stopped'}")
        return 1 if any("failed" in meta for meta in outcomes) else 0
    when = time.strftime("%H:%M", time.localtime(deadline)) if deadline else "the queue is empty"
    packing = f", up to {args.pack} runs per job" if args.pack > 1 else ""
    whole = ", only runs that finish by then" if args.whole_runs else ""
    print(f"softac runs: {args.jobs} job(s){packing} until {when}{whole}; checkpoints in {runs_dir()}", flush=True)
    return work(plan.path, args.jobs, deadline, args.only, plan.results_root, pack=args.pack,
                whole_runs=args.whole_runs)
