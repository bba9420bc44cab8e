"""Chapter 9's gallery, kept out of the reader's way: which experiment holds which arm, the late readings of a run's
dashboard, each bug's signature as a check on the committed runs (asserted where it is a mechanical effect of the
planted line, else an observation with its rank p), and the tables. The package measures (softac.lab.dashboard,
softac.lab.bugs); the chapter speaks, and its sentences are checked here against the runs."""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from softac.lab.dashboard import by_seed

TASKS = {"pendulum": "Pendulum-v1", "hopper": "Hopper-v5"}
# the evaluations a signature reads, once the healthy learner has settled: from 10k of Pendulum's 15k steps (the last
# third), from 30k of Hopper's 50k (the last 40%)
LATE = {"Pendulum-v1": 10_000, "Hopper-v5": 30_000}


class Table:
    """Markdown that a notebook shows as a table and a terminal (or a test reading stdout) prints as its text."""

    def __init__(self, text: str):
        self.text = text

    def __str__(self) -> str:
        return self.text

    __repr__ = __str__

    def _repr_markdown_(self) -> str:
        return self.text


def experiment(task: str, arm: str) -> str:
    """The plan's name of one arm of the gallery, e.g. ("pendulum", "mean-of-twins") -> "ch09-pendulum-mean-of-twins"."""
    return f"ch09-{task}-{arm}"


def gallery(plan, task: str) -> dict[str, list[dict]]:
    """arm -> its committed evaluation rows (all seeds), for every arm of ``task`` the plan declares; an arm with no
    committed row yet is absent."""
    arms = {}
    for name in plan.experiments:
        prefix = f"ch09-{task}-"
        if name.startswith(prefix):
            rows = plan.rows(name)
            if rows:
                arms[name[len(prefix):]] = rows
    return arms


def planned_seeds(plan, task: str, arm: str) -> list[int]:
    return sorted({item.run.seed for item in plan.items_of(experiment(task, arm))})


def seeds_in(rows: list[dict], final_step: int) -> list[int]:
    """The seeds whose runs have reached ``final_step``."""
    return sorted({int(r["seed"]) for r in rows if int(r["step"]) >= final_step})


def late(rows: list[dict], column: str, env_id: str, reduce=np.nanmedian) -> dict[int, float]:
    """seed -> ``reduce`` of ``column`` over the run's late evaluations (from LATE[env_id] on)."""
    steps, values = by_seed(rows, column)
    seeds = sorted({r.get("seed", 0) for r in rows})
    keep = steps >= LATE[env_id]
    out = {}
    for seed, row in zip(seeds, values):
        window = row[keep]
        if np.isfinite(window).any():
            out[int(seed)] = float(reduce(window[np.isfinite(window)]))
    return out


def spread(values: dict[int, float], digits: int | str = 2) -> str:
    """"0.69 (0.66 to 0.71)": the median over seeds and the range; one seed: its value. ``digits``: decimals, or a
    format spec such as ".2g" for numbers that span powers of ten."""
    if not values:
        return "-"
    v = np.array(list(values.values()))
    fmt = f"{{:{digits}}}" if isinstance(digits, str) else f"{{:,.{digits}f}}"
    if len(v) == 1:
        return fmt.format(v[0])
    return f"{fmt.format(np.median(v))} ({fmt.format(v.min())} to {fmt.format(v.max())})"


def _float(value) -> float:
    return math.nan if value in ("", None) else float(value)


def _runs(rows: list[dict]) -> dict[int, list[dict]]:
    """seed -> that seed's rows, by step."""
    out = {}
    for r in rows:
        out.setdefault(int(r.get("seed", 0)), []).append(r)
    return {seed: sorted(run, key=lambda r: int(r["step"])) for seed, run in sorted(out.items())}


def first_learning(rows: list[dict], column: str) -> dict[int, float]:
    """seed -> ``column`` at the run's first evaluation that has it (for the updates' readings, the first window
    with updates: the random warm-up has none)."""
    out = {}
    for seed, run in _runs(rows).items():
        found = [v for v in (_float(r.get(column)) for r in run) if math.isfinite(v)]
        if found:
            out[seed] = found[0]
    return out


def lag_free_gaps(run: list[dict]) -> dict[int, float]:
    """step -> the learner's entropy minus the measured one, the window's lag taken out, for one seed's rows.
    ``entropy_learner`` averages the window's updates and ``entropy`` is read at the window's end, so while the
    entropy falls the first sits above the second with no bug at all. The learner's is compared instead with the mean
    of the measured entropy at the window's two ends (eq. lag-free-gap)."""
    run = sorted(run, key=lambda r: int(r["step"]))
    out = {}
    for before, now in itertools.pairwise(run):
        start, end, learner = (_float(before.get("entropy")), _float(now.get("entropy")),
                               _float(now.get("entropy_learner")))
        if all(math.isfinite(v) for v in (start, end, learner)):
            out[int(now["step"])] = learner - (start + end) / 2
    return out


def rank_p(bug: dict[int, float], healthy: dict[int, float], direction: str) -> float:
    """One-sided exact rank test (Mann-Whitney): the share of the ways to split the pooled seeds into two groups of
    these sizes whose "bug" group lies at least as far to ``direction`` ("greater" or "less") of the other. At three
    seeds a side the smallest it can be is 1/20 (chapter 5's box); nan with a side empty."""
    b, h = list(bug.values()), list(healthy.values())
    if not b or not h:
        return math.nan
    sign = 1.0 if direction == "greater" else -1.0

    def u(group, rest):  # pairs where the group is beyond the rest, ties counted half
        return sum((sign * (x - y) > 0) + 0.5 * (x == y) for x in group for y in rest)

    pooled, observed = b + h, u(b, h)
    splits = list(itertools.combinations(range(len(pooled)), len(b)))
    beyond = 0
    for chosen in splits:
        group = [pooled[i] for i in chosen]
        rest = [pooled[i] for i in range(len(pooled)) if i not in chosen]
        beyond += u(group, rest) >= observed - 1e-12
    return beyond / len(splits)


@dataclass(frozen=True)
class Signature:
    """What a bug's dashboard shows, as a sentence and as a check on the committed runs: ``reading(rows, env_id)``
    gives seed -> the number the sentence is about; ``holds(bug_values, healthy_values)`` says whether it holds for
    every committed seed of the bug against every committed seed of the healthy arm.

    ``asserted``: the planted line forces the reading on every seed (an entropy gap of log 2, a temperature that
    climbs at every evaluation), and the chapter asserts it on the book's results. Otherwise the runs show it without
    the line forcing it (mean-of-twins' bias, stale-next-action's TD error), and the chapter prints it as an observation with its one-sided
    rank p against the healthy arm, on the side ``direction`` says: a measure of separation, not a declared test."""

    bug: str
    sentence: str
    measure: str
    reading: Callable
    holds: Callable
    asserted: bool
    direction: str = "greater"


def late_entropy_gap(rows, env_id):
    """seed -> the median over the late windows of the lag-free entropy gap (learner's minus measured, nats)."""
    out = {}
    for seed, run in _runs(rows).items():
        late_gaps = [v for step, v in lag_free_gaps(run).items() if step >= LATE[env_id]]
        if late_gaps:
            out[seed] = float(np.median(late_gaps))
    return out


def _column(column, reduce=np.nanmedian):
    return lambda rows, env_id: late(rows, column, env_id, reduce)


def _ratio(numerator, denominator):
    """seed -> the late median of ``numerator`` over the late median of ``denominator``."""
    def reading(rows, env_id):
        top, bottom = late(rows, numerator, env_id, np.nanmedian), late(rows, denominator, env_id, np.nanmedian)
        return {s: top[s] / bottom[s] for s in top if s in bottom and bottom[s] != 0}
    return reading


def _smallest_log_alpha_step(rows, env_id):
    """seed -> the smallest change of log(alpha used) from one evaluation to the next, over the run's learning."""
    out = {}
    for seed, run in _runs(rows).items():
        alphas = [_float(r.get("alpha_used")) for r in run]
        logs = [math.log(a) for a in alphas if math.isfinite(a) and a > 0]
        if len(logs) > 1:
            out[seed] = float(min(np.diff(logs)))
    return out


def _highest_entropy_over_target(rows, env_id):
    """seed -> the largest reading, over the run's learning, of the learner's entropy minus its target."""
    out = {}
    for seed, run in _runs(rows).items():
        gaps = [_float(r.get("entropy_learner")) - _float(r.get("target_entropy")) for r in run]
        gaps = [g for g in gaps if math.isfinite(g)]
        if gaps:
            out[seed] = float(max(gaps))
    return out


def _above_all(margin=0.0):
    return lambda bug, healthy: bool(bug) and bool(healthy) and min(bug.values()) > max(healthy.values()) + margin


def _below_all(margin=0.0):
    return lambda bug, healthy: bool(bug) and bool(healthy) and max(bug.values()) < min(healthy.values()) - margin


def _every(test):
    return lambda bug, healthy: bool(bug) and all(test(v) for v in bug.values())


# what the exercise prints of the mystery run beside the healthy seeds: one late reading for each kind of signature,
# so that the printout favours no bug
MYSTERY_READINGS = {  # in the dashboard's order, so that the list does not point at the answer
    "temperature used": _column("alpha_used"),
    "the agent's temperature over the one used": _ratio("alpha", "alpha_used"),
    "learner's minus measured entropy, lag-free (nats)": late_entropy_gap,
    "critic minus soft return (bias)": _column("bias"),
    "TD error": _column("td_error"),
    "share of actions at the edge": _column("saturated"),
}

LOG_2 = math.log(2.0)
# the missing tanh correction's gap: predicted at several nats (chapter 9: the learner's entropy near 3.42 a
# dimension, the measured one far lower), measured at 69-76 on Pendulum (its mean far past the box's edge); its
# signature asks for more than twice log 2, so that the other log-probability bug, a constant log 2 (within a quarter
# nat), cannot show it too
NO_TANH_GAP = 1.5


def _log_2_beyond_healthy(bug, healthy):
    """Every bug seed's gap log 2 beyond the healthy seeds' median gap, within a quarter nat; every healthy gap within
    a quarter nat of 0."""
    if not bug or not healthy:
        return False
    centre = float(np.median(list(healthy.values())))
    return all(abs(v - centre - LOG_2) < 0.25 for v in bug.values()) and all(abs(v) < 0.25 for v in healthy.values())


SIGNATURES: dict[str, list[Signature]] = {"Pendulum-v1": [
    # asserted: what the planted line forces on every seed
    Signature("log-pi-in-env-units",
              "the learner's entropy sits log 2 = 0.69 nats above the measured one, beyond the healthy gap (within "
              "a quarter nat)", "learner's minus measured entropy, lag-free, late (nats)", late_entropy_gap,
              _log_2_beyond_healthy, asserted=True),
    Signature("no-tanh-correction",
              "the learner's entropy sits above the measured one, by more than 1.5 nats beyond the healthy gap "
              "(over twice log-pi-in-env-units' log 2)",
              "learner's minus measured entropy, lag-free, late (nats)", late_entropy_gap, _above_all(NO_TANH_GAP),
              asserted=True),
    # for any positive log alpha = x, e^x / x >= e > 2; a healthy run's two differ only by the window's lag, which
    # under Adam (lr 3e-4, 1,000 updates a window) keeps the ratio within about 0.86 (alpha falling at full speed) to
    # 1.16 (climbing, as in target-entropy-sign); the committed arms without this bug read 0.86-0.97
    Signature("alpha-without-exp",
              "the updates use another temperature than the agent's own e^(log alpha): late, the agent's is over "
              "twice the one used, where a healthy run's two agree within a quarter",
              "the agent's temperature over the one the updates used, late", _ratio("alpha", "alpha_used"),
              lambda bug, healthy: bool(bug) and bool(healthy) and min(bug.values()) > 2
              and all(0.75 < v < 1.25 for v in healthy.values()), asserted=True),
    Signature("frozen-target",
              "the critic sits far above the soft return it should estimate: over 100 beyond the healthy critic",
              "critic minus soft Monte-Carlo return (bias), late", _column("bias"), _above_all(100.0), asserted=True),
    # the target never moves, so the critic fits it far better than a healthy critic fits a moving one
    Signature("frozen-target", "its TD error sits far below the healthy one's: under a fifth of it",
              "TD error, late", _column("td_error"), lambda bug, healthy: bool(bug) and bool(healthy)
              and max(bug.values()) < 0.2 * min(healthy.values()), asserted=True),
    Signature("reward-scale-100", "the TD error is more than ten times the healthy one's", "TD error, late",
              _column("td_error"), lambda bug, healthy: bool(bug) and bool(healthy)
              and min(bug.values()) > 10 * max(healthy.values()), asserted=True),
    Signature("target-entropy-sign", "the temperature rises from every evaluation to the next",
              "the smallest change of log alpha between evaluations", _smallest_log_alpha_step,
              _every(lambda v: v > 0), asserted=True),
    Signature("target-entropy-sign", "the learner's entropy stays below its target",
              "the learner's entropy minus its target, at its highest", _highest_entropy_over_target,
              _every(lambda v: v < 0), asserted=True),
    # observed: what the runs show without the line forcing it, with its rank p
    Signature("no-tanh-correction", "most actions sit at the box's edge",
              "share of actions with |tanh u| > 0.99, late", _column("saturated"),
              lambda bug, healthy: _above_all()(bug, healthy) and min(bug.values()) > 0.5, asserted=False),
    Signature("mean-of-twins", "the critic overestimates more than the healthy critic does", "bias, late",
              _column("bias"), _above_all(), asserted=False),
    Signature("stale-next-action",
              "the critic sits below the soft return of the policy it is measured on: it values an older policy",
              "bias, late", _column("bias"), _below_all(), asserted=False, direction="less"),
    Signature("stale-next-action", "the TD error runs above the healthy one's", "TD error, late", _column("td_error"),
              _above_all(), asserted=False),
    Signature("truncation-as-termination", "the TD error runs above the healthy one's", "TD error, late",
              _column("td_error"), _above_all(), asserted=False),
], "Hopper-v5": [
    Signature("no-termination-mask", "the critic sits above the soft return, beyond the healthy critic",
              "bias, late", _column("bias"), _above_all(), asserted=False),
    Signature("no-termination-mask", "the robot learns less than the healthy one", "return, late",
              _column("return_mean"), _below_all(), asserted=False, direction="less"),
    Signature("no-tanh-correction",
              "the learner's entropy sits above the measured one: more than 1.5 nats beyond the healthy gap",
              "learner's minus measured entropy, lag-free, late (nats)", late_entropy_gap, _above_all(NO_TANH_GAP),
              asserted=True),
    Signature("no-tanh-correction", "most actions sit at the box's edge",
              "share of actions with |tanh u| > 0.99, late", _column("saturated"),
              lambda bug, healthy: _above_all()(bug, healthy) and min(bug.values()) > 0.5, asserted=False),
    Signature("mean-of-twins", "the critic overestimates more than the healthy critic does", "bias, late",
              _column("bias"), _above_all(), asserted=False),
]}


def signature_rows(arms: dict[str, list[dict]], env_id: str, final_step: int) -> list[dict]:
    """One row per signature of ``env_id`` whose bug has committed runs: the measure, the healthy seeds' and the bug's
    readings (over the seeds that reached ``final_step``), whether the sentence holds on them, whether the chapter
    asserts it, and the one-sided rank p of the bug's seeds against the healthy ones."""
    healthy = arms.get("healthy")
    out = []
    for signature in SIGNATURES[env_id]:
        bug = signature.bug
        if bug not in arms or healthy is None:
            continue
        finished = [r for r in arms[bug] if int(r["seed"]) in seeds_in(arms[bug], final_step)]
        healthy_finished = [r for r in healthy if int(r["seed"]) in seeds_in(healthy, final_step)]
        if not finished or not healthy_finished:
            continue
        bug_values = signature.reading(finished, env_id)
        healthy_values = signature.reading(healthy_finished, env_id)
        out.append({"bug": bug, "sentence": signature.sentence, "measure": signature.measure,
                    "healthy": healthy_values, "planted": bug_values, "asserted": signature.asserted,
                    "p": rank_p(bug_values, healthy_values, signature.direction),
                    "holds": bool(signature.holds(bug_values, healthy_values))})
    return out


def signature_table(rows: list[dict]) -> Table:
    lines = ["| bug | what the dashboard shows | measured as | healthy seeds | with the bug | holds | checked as |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        checked = "asserted" if r["asserted"] else f"observed, p = {r['p']:.2f}"
        sentence, measure = (text.replace("|", "\\|") for text in (r["sentence"], r["measure"]))  # | ends a cell
        lines.append(f"| `{r['bug']}` | {sentence} | {measure} | {spread(r['healthy'])} | "
                     f"{spread(r['planted'])} | {'yes' if r['holds'] else '**no**'} | {checked} |")
    return Table("\n".join(lines))


def final_values(rows: list[dict], column: str, final_step: int) -> dict[int, float]:
    """seed -> ``column`` at ``final_step``."""
    return {int(r["seed"]): float(r[column]) for r in rows
            if int(r["step"]) == final_step and r.get(column) not in ("", None)}


def final_returns(arms: dict[str, list[dict]], final_step: int) -> dict[str, dict[int, float]]:
    """arm -> seed -> the return at ``final_step``."""
    finals = {arm: final_values(rows, "return_mean", final_step) for arm, rows in arms.items()}
    return {arm: values for arm, values in finals.items() if values}


def state_line(plan, task: str, arms: dict[str, list[dict]], final_step: int) -> str:
    """Which arms of ``task`` are in, seed by seed: what a reader needs before reading a figure."""
    parts = []
    for name in plan.experiments:
        prefix = f"ch09-{task}-"
        if not name.startswith(prefix):
            continue
        arm = name[len(prefix):]
        done = seeds_in(arms.get(arm, []), final_step)
        planned = planned_seeds(plan, task, arm)
        parts.append(f"{arm} {len(done)}/{len(planned)}")
    return f"{TASKS[task]}, seeds finished of those planned: " + ", ".join(parts)
