"""Statistics over seeds for a comparison declared in advance (chapter 5's box "what n seeds can tell you").

A comparison of two learners is a set of tasks (robots), each with n seeds of learner A and m of learner B, and a
direction fixed before the runs ("A ends above B"). Three numbers answer it:

* the probability of improvement on a task, P(A > B) = U / (n m), U the Mann-Whitney count of pairs (a_i, b_j)
  with a_i > b_j (ties a half): 1 when every A seed lies above every B seed, 0.5 when they are interleaved evenly;
* across tasks, its mean over tasks (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical Precipice"),
  with a stratified bootstrap interval (seeds resampled within each task, each side on its own);
* a one-sided p for the direction: the share of relabellings of the pooled seeds, within each task, whose mean
  probability of improvement is at least the observed one. With one task this is the exact one-sided
  Mann-Whitney test; it is exact (every relabelling) while their number is small, and a fixed-seed Monte Carlo
  estimate beyond that.

The smallest one-sided p a design can give is 1 / prod_k C(n_k + m_k, n_k): 1/20 with three seeds a side on one
task, 1/184,756 with ten. Two-sided, twice that: 0.10 at three seeds a side, which is why three seeds can never
reach 5% two-sided.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from math import comb

import numpy as np
from scipy.stats import binom, bootstrap, mannwhitneyu, permutation_test, trim_mean

EXACT_LIMIT = 200_000  # relabellings enumerated exactly up to this many; Monte Carlo beyond
MONTE_CARLO_DRAWS = 100_000
BOOTSTRAP_DRAWS = 20_000


def _scores(values, name: str) -> np.ndarray:
    scores = np.asarray(values, dtype=np.float64)
    if scores.ndim != 1 or scores.size == 0 or not np.all(np.isfinite(scores)):
        raise ValueError(f"{name} must be a non-empty list of finite per-seed scores, got {values!r}")
    return scores


def probability_of_improvement(a, b) -> float:
    """P(A > B) over every pair of one A seed and one B seed, ties counting a half: U / (n m)."""
    a, b = _scores(a, "a"), _scores(b, "b")
    wins = (a[:, None] > b[None, :]).sum() + 0.5 * (a[:, None] == b[None, :]).sum()
    return float(wins / (a.size * b.size))


def smallest_p(sizes) -> float:
    """The smallest one-sided p that tasks with (n_k, m_k) seeds can give: complete separation on every task."""
    p = 1.0
    for n, m in sizes:
        p /= comb(n + m, n)
    return p


def _relabellings(n: int, m: int):
    """Every way to choose which n of the n + m pooled seeds are A's, as a boolean mask (n + m,)."""
    for chosen in itertools.combinations(range(n + m), n):
        mask = np.zeros(n + m, dtype=bool)
        mask[list(chosen)] = True
        yield mask


def one_sided_p(tasks, seed: int = 0, joint: bool = False) -> float:
    """One-sided p for "A above B": the probability, with A's and B's seeds exchangeable within each task, that the
    mean probability of improvement over tasks is at least the observed one. ``tasks``: [(a_scores, b_scores), ...].
    Exact when the relabellings number at most EXACT_LIMIT, else MONTE_CARLO_DRAWS random ones (seeded), counting
    the observed labelling once (so p is never 0).

    ``joint``: the tasks measure the same units (the same actors under several perturbations, each in the same order
    in every task), so a relabelling moves a unit's label in every task at once. Relabelling each task on its own
    would treat correlated measurements as independent ones and give too small a p."""
    pooled, sizes = [], []
    for a, b in tasks:
        a, b = _scores(a, "a"), _scores(b, "b")
        pooled.append(np.concatenate([a, b]))
        sizes.append((a.size, b.size))
    if not pooled:
        raise ValueError("a comparison needs at least one task")

    def statistic(masks) -> np.ndarray:  # masks: per task (D, n + m) -> mean PoI over tasks, (D,)
        total = 0.0
        for values, mask, (n, m) in zip(pooled, masks, sizes):
            greater = (values[:, None] > values[None, :]) + 0.5 * (values[:, None] == values[None, :])
            # U for each draw: sum over i in A, j in B of greater[i, j]
            u = np.einsum("di,ij,dj->d", mask.astype(float), greater, (~mask).astype(float))
            total = total + u / (n * m)
        return total / len(pooled)

    observed = statistic([np.arange(n + m)[None, :] < n for n, m in sizes])[0]
    if joint:
        if len(set(sizes)) != 1:
            raise ValueError(f"a joint relabelling needs the same units in every task, got sizes {sizes}")
        n, m = sizes[0]
        masks = np.array(list(_relabellings(n, m)))  # comb(n + m, n) <= EXACT_LIMIT for any arm size used here
        return float(np.mean(statistic([masks] * len(sizes)) >= observed - 1e-12))
    count = 1
    for n, m in sizes:
        count *= comb(n + m, n)
    if count <= EXACT_LIMIT:
        per_task = [np.array(list(_relabellings(n, m))) for n, m in sizes]
        index = np.array(list(itertools.product(*[range(len(t)) for t in per_task])))
        stats = statistic([t[index[:, k]] for k, t in enumerate(per_task)])
        return float(np.mean(stats >= observed - 1e-12))
    rng = np.random.default_rng(seed)
    masks = []
    for n, m in sizes:
        order = np.argsort(rng.random((MONTE_CARLO_DRAWS, n + m)), axis=1)
        masks.append(order < n)  # a uniformly random n-subset per draw
    stats = statistic(masks)
    return float((1 + np.sum(stats >= observed - 1e-12)) / (MONTE_CARLO_DRAWS + 1))


def _resample(scores: np.ndarray, draws: int, rng) -> np.ndarray:
    """(draws, n): each row n seeds drawn with replacement from ``scores``."""
    return scores[rng.integers(0, scores.size, size=(draws, scores.size))]


def _check_bootstrappable(tasks) -> list[tuple[np.ndarray, np.ndarray]]:
    tasks = [(_scores(a, "a"), _scores(b, "b")) for a, b in tasks]
    if not tasks or any(a.size < 2 or b.size < 2 for a, b in tasks):
        raise ValueError("a bootstrap interval needs at least 2 seeds a side on every task")
    return tasks


def _percentiles(values: np.ndarray, confidence: float) -> tuple[float, float]:
    low, high = np.percentile(values, [50 * (1 - confidence), 50 * (1 + confidence)])
    return float(low), float(high)


def difference_interval(a, b, confidence: float = 0.95, draws: int = BOOTSTRAP_DRAWS,
                            seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap interval of IQM(A) - IQM(B), each side's seeds resampled on its own."""
    ((a, b),) = _check_bootstrappable([(a, b)])
    rng = np.random.default_rng(seed)
    values = trim_mean(_resample(a, draws, rng), 0.25, axis=1) - trim_mean(_resample(b, draws, rng), 0.25, axis=1)
    return _percentiles(values, confidence)


def probability_interval(tasks, confidence: float = 0.95, draws: int = BOOTSTRAP_DRAWS,
                         seed: int = 0) -> tuple[float, float]:
    """Stratified percentile-bootstrap interval of the mean probability of improvement over tasks: within each
    task, each side's seeds resampled with replacement on their own (Agarwal et al. 2021)."""
    tasks = _check_bootstrappable(tasks)
    rng = np.random.default_rng(seed)
    total = np.zeros(draws)
    for a, b in tasks:
        ra, rb = _resample(a, draws, rng), _resample(b, draws, rng)
        wins = (ra[:, :, None] > rb[:, None, :]).mean(axis=(1, 2)) + 0.5 * (ra[:, :, None] == rb[:, None, :]).mean(axis=(1, 2))
        total += wins
    return _percentiles(total / len(tasks), confidence)


def iqm(values) -> float:
    """Interquartile mean: floor(n/4) seeds dropped at each end, the mean of the rest."""
    return float(trim_mean(_scores(values, "values"), 0.25))


def mean_probability_of_improvement(tasks) -> float:
    return float(np.mean([probability_of_improvement(a, b) for a, b in tasks]))


@dataclass(frozen=True)
class Comparison:
    """The reading of one declared comparison: per task the IQM difference A - B with its bootstrap interval and
    the one-sided p, and across tasks the mean probability of improvement with its interval and the one-sided p."""

    tasks: tuple[str, ...]
    difference: dict  # task -> IQM(A) - IQM(B)
    difference_interval: dict  # task -> (low, high), 95%
    p_per_task: dict  # task -> one-sided p on that task alone
    probability: float  # mean over tasks of P(A > B)
    probability_interval: tuple[float, float]
    p: float  # one-sided p across tasks (the declared test)


def compare(tasks: dict, seed: int = 0, joint: bool = False) -> Comparison:
    """``tasks``: {task: (a_scores, b_scores)}, direction "A above B"; ``joint``: as in one_sided_p."""
    names = tuple(tasks)
    pairs = [tasks[t] for t in names]
    difference, interval, p_task = {}, {}, {}
    for t in names:
        a, b = tasks[t]
        difference[t] = iqm(a) - iqm(b)
        interval[t] = difference_interval(a, b, seed=seed)
        p_task[t] = one_sided_p([tasks[t]], seed=seed)
    return Comparison(names, difference, interval, p_task, mean_probability_of_improvement(pairs),
                      probability_interval(pairs, seed=seed),
                      one_sided_p(pairs, seed=seed, joint=joint))


# ---------------------------------------------------------------------------------------------- declared comparisons
@dataclass(frozen=True)
class Reading:
    """A declared comparison (the plan's [[hypothesis]]) read on the committed results.

    ``scores[task]`` = (A's per-seed values, B's), each {seed: value} for the seeds that have reached the step.
    ``comparison`` is None until every declared seed of both arms is in; ``decided`` says whether the one-sided
    test rejects "no difference" in the declared direction at the declared alpha."""

    hypothesis: object  # softac.lab.runs.Hypothesis
    scores: dict
    comparison: Comparison | None

    @property
    def complete(self) -> bool:
        return self.comparison is not None

    @property
    def seeds_in(self) -> tuple[int, int]:
        """Seeds committed so far, arm A and arm B, summed over tasks."""
        return (sum(len(a) for a, _ in self.scores.values()), sum(len(b) for _, b in self.scores.values()))

    @property
    def seeds_declared(self) -> int:
        return self.hypothesis.seeds_per_arm * len(self.hypothesis.tasks)

    @property
    def decided(self) -> bool:
        return self.complete and self.comparison.p <= self.hypothesis.alpha


MEASURE_COLUMNS = {"return": "return_mean", "success_rate": "success_rate"}  # a plan measure: its evaluation column


def _value_at(path, step: int, measure: str = "return") -> float | None:
    import csv

    if not path.exists():
        return None
    column = MEASURE_COLUMNS[measure]
    for row in csv.DictReader(path.open()):
        if int(float(row["step"])) == step:
            if not row.get(column):
                raise ValueError(f"{path}: the evaluation at step {step:,} has no {column} column (an env that "
                                 "reports no info['success'] has no success rate)")
            return float(row[column])
    return None


def kept_shares(path, perturbation: str) -> dict[str, float]:
    """From a robustness sweep's CSV (benchmarks/robustness.py): each actor's mean return at the perturbation's
    largest size over its return with no perturbation (size 0), keyed by the actor's path as the sweep names it."""
    import csv

    returns: dict[str, dict[float, float]] = {}
    for row in csv.DictReader(open(path)):
        if row["perturbation"] == perturbation:
            returns.setdefault(row["actor"], {})[float(row["size"])] = float(row["return_mean"])
    return {actor: by_size[max(by_size)] / by_size[0.0] for actor, by_size in returns.items()
            if 0.0 in by_size and by_size[0.0] != 0 and len(by_size) > 1}


def read_hypothesis(plan, name: str, seed: int = 0) -> Reading:
    """Read the plan's hypothesis ``name`` on the results under ``plan.results_root``. The test runs in the
    declared direction: for alternative "less" the arms swap inside the test (B above A), and the reading reports
    differences and probabilities as A against B either way. Each arm is read at its own step (a continuation
    counts its source's steps); a "kept_share" comparison reads its committed sweep, one task per perturbation."""
    h = plan.hypotheses[name]
    scores = {}
    if h.measure == "kept_share":
        (env_id,) = h.envs
        sweep = plan.results_root / h.sweep
        for perturbation in h.perturbations:
            shares = kept_shares(sweep, perturbation) if sweep.exists() else {}
            sides = []
            for arm in (h.a, h.b):
                values = {}
                for s, key in arm.runs[env_id].items():
                    found = [v for actor, v in shares.items() if actor.endswith(f"{key}_actor.pt")]
                    if found:
                        values[s] = found[0]
                sides.append(values)
            scores[perturbation] = tuple(sides)
    else:
        for task in h.envs:
            sides = []
            for arm in (h.a, h.b):
                values = {}
                for s, key in arm.runs[task].items():
                    value = _value_at(plan.results_root / f"{key}.csv", arm.step or h.step, h.measure)
                    if value is not None:
                        values[s] = value
                sides.append(values)
            scores[task] = tuple(sides)
    complete = all(len(a) == len(b) == h.seeds_per_arm for a, b in scores.values())
    comparison = None
    joint = h.measure == "kept_share"  # the same actors in every perturbation: relabel them jointly
    if complete:
        tasks = {t: ([a[s] for s in sorted(a)], [b[s] for s in sorted(b)]) for t, (a, b) in scores.items()}
        if h.alternative == "greater":
            comparison = compare(tasks, seed=seed, joint=joint)
        else:  # test "B above A", report A against B
            flipped = compare({t: (b, a) for t, (a, b) in tasks.items()}, seed=seed, joint=joint)
            comparison = Comparison(
                flipped.tasks, {t: -d for t, d in flipped.difference.items()},
                {t: (-hi, -lo) for t, (lo, hi) in flipped.difference_interval.items()}, flipped.p_per_task,
                1 - flipped.probability, (1 - flipped.probability_interval[1], 1 - flipped.probability_interval[0]),
                flipped.p)
    return Reading(h, scores, comparison)


# ---------------------------------------------------------------------------------------------- how a table shows seeds
INTERVAL_SEEDS = 8  # below this many seeds a side a bootstrap interval says little (chapter 5's box): show the range


def _number(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.1f}" if abs(x) >= 1 else f"{x:.2f}"


def seeds_cell(values) -> str:
    """How a table shows one arm's seeds: with fewer than INTERVAL_SEEDS, "mean (worst to best)"; with at least
    that many, "IQM [95% bootstrap interval]"."""
    scores = _scores(values, "values")
    if scores.size < INTERVAL_SEEDS:
        return f"{_number(scores.mean())} ({_number(scores.min())} to {_number(scores.max())})"
    rng = np.random.default_rng(0)
    draws = trim_mean(_resample(scores, BOOTSTRAP_DRAWS, rng), 0.25, axis=1)
    low, high = _percentiles(draws, 0.95)
    return f"{_number(iqm(scores))} [{_number(low)}, {_number(high)}]"


def verdict_rows(readings) -> list[dict]:
    """One row per declared comparison and robot, for a chapter's verdict table: the pair, seeds a side, each arm's
    median, the IQM difference A - B with its interval, the one-sided p on that robot, and (on the first robot's row)
    the declared test's p across robots and whether it decided. A reading still missing seeds says how many are in."""
    rows = []
    for reading in readings:
        h, c = reading.hypothesis, reading.comparison
        for i, task in enumerate(h.tasks):
            a, b = reading.scores[task]
            robot = f"{h.envs[0]}, {task}" if h.measure == "kept_share" else task  # task: a perturbation there
            row = {"comparison": f"{h.a.label} vs {h.b.label}" if i == 0 else "", "robot": robot,
                   "seeds": f"{len(a)} v {len(b)}" + ("" if c else f" of {h.seeds_per_arm}"),
                   "A (median)": _number(float(np.median(list(a.values())))) if a else "-",
                   "B (median)": _number(float(np.median(list(b.values())))) if b else "-"}
            if c is None:
                row |= {"difference A - B [95%]": "pending", "p (this robot)": "", "verdict": "pending" if i == 0 else ""}
            else:
                low, high = c.difference_interval[task]
                row |= {"difference A - B [95%]": f"{_number(c.difference[task])} [{_number(low)}, {_number(high)}]",
                        "p (this robot)": f"{c.p_per_task[task]:.3g}",
                        "verdict": (f"{'decided' if reading.decided else 'not decided'}: p = {c.p:.3g}" if i == 0 else "")}
            rows.append(row)
    return rows


def markdown_table(rows: list[dict]) -> str:
    """Rows of equal keys as a Markdown table (IPython.display.Markdown shows it as one)."""
    if not rows:
        return ""
    keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "|".join("---" for _ in keys) + "|"]
    lines += ["| " + " | ".join(str(row[k]) for k in keys) + " |" for row in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- one robot's seeds
# Median, interquartile mean (IQM) and worst-to-best range over seeds, and a 95% percentile-bootstrap interval for
# the IQM (Agarwal et al. 2021), from SciPy's own pieces (scipy.stats.trim_mean, scipy.stats.bootstrap), not the
# rliable package: rliable resolves against the project's pins, but brings ten packages (arch, statsmodels, pandas,
# seaborn, absl-py and their dependencies) for a few functions, and its stratified bootstrap (runs resampled within
# each task) is, for one robot at a time, a bootstrap over its seeds. The interval uses rliable's defaults:
# percentile method, 50,000 resamples.

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 50_000  # rliable's default


def _seed_scores(values) -> np.ndarray:
    scores = np.asarray(values, dtype=np.float64)
    if scores.ndim != 1 or len(scores) == 0:
        raise ValueError(f"expected a non-empty 1-D array of per-seed returns, got shape {scores.shape}")
    if not np.all(np.isfinite(scores)):
        raise ValueError(f"per-seed returns must be finite, got {scores.tolist()} (drop the seeds that have not "
                         "reached this step before summarising)")
    return scores


def interquartile_mean(values) -> float:
    """The mean of the middle half of the seeds: ``floor(n/4)`` dropped at each end (the mean for n < 4)."""
    return float(trim_mean(_seed_scores(values), 0.25))


def iqm_confidence_interval(values, confidence: float = CONFIDENCE, n_resamples: int = BOOTSTRAP_RESAMPLES,
                            seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap interval for the IQM, resampling seeds with replacement.

    Agarwal et al.'s stratified bootstrap resamples the runs within each task; with one robot (one task) that
    is a bootstrap over its seeds. Needs at least 2 seeds: one seed has no spread to resample. A resample's
    IQM is the worst seed whenever at least n - floor(n/4) of its n draws are the worst seed
    (``prob_resampled_iqm_is_the_worst``); for n <= 4 that is above (1 - 0.95) / 2, so the 95% interval is
    then the whole worst-to-best range."""
    scores = _seed_scores(values)
    if len(scores) < 2:
        raise ValueError(f"a bootstrap interval needs at least 2 seeds, got {len(scores)}")
    result = bootstrap((scores,), lambda x, axis: trim_mean(x, 0.25, axis=axis), n_resamples=n_resamples,
                       confidence_level=confidence, method="percentile", vectorized=True,
                       rng=np.random.default_rng(seed))
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def prob_resampled_iqm_is_the_worst(n: int) -> float:
    """P(the IQM of a bootstrap resample of n distinct seeds equals the worst seed): the middle n - 2 floor(n/4)
    of the sorted resample are all the worst seed iff at least n - floor(n/4) of the n draws are, each draw
    being the worst with probability 1/n. 1/4, 1/27, 13/256, 21/3125 for n = 2, 3, 4, 5: above 2.5% up to n = 4."""
    if n < 1:
        raise ValueError(f"n must be a positive number of seeds, got {n}")
    return float(binom.sf(n - n // 4 - 1, n, 1 / n))


@dataclass(frozen=True)
class SeedStatistics:
    """What the seeds of one robot at one step count say. ``iqm_interval`` is None with a single seed."""

    returns: tuple[float, ...]  # one per seed
    median: float
    iqm: float
    worst: float
    best: float
    iqm_interval: tuple[float, float] | None

    @property
    def n_seeds(self) -> int:
        return len(self.returns)

    @property
    def interval_is_the_range(self) -> bool:
        return self.iqm_interval is not None and bool(np.allclose(self.iqm_interval, (self.worst, self.best)))


def seed_statistics(values, confidence: float = CONFIDENCE, seed: int = 0) -> SeedStatistics:
    """Median, IQM, worst, best and the IQM's bootstrap interval of per-seed returns (finite, at least one)."""
    scores = _seed_scores(values)
    interval = iqm_confidence_interval(scores, confidence, seed=seed) if len(scores) >= 2 else None
    return SeedStatistics(tuple(scores.tolist()), float(np.median(scores)), interquartile_mean(scores),
                          float(scores.min()), float(scores.max()), interval)


def rank_test_p(a, b, alternative: str = "two-sided") -> float:
    """Two-sided p-value of the Mann-Whitney U statistic by exact permutation over every split of the pooled seeds:
    the same as SciPy's exact Mann-Whitney p without ties, and still exact with ties (SciPy's exact method assumes
    none: for [0, 0, 3] against [0, 0, 0] it gives 0.70, where every split is at least as extreme, p = 1).
    ``alternative="greater"``: one-sided, for a direction fixed before the runs, the share of splits whose ``a`` lies
    at least as far above ``b`` (complete separation of three seeds against three: 1/20)."""
    if alternative not in ("two-sided", "greater"):
        raise ValueError(f"alternative must be 'two-sided' or 'greater', got {alternative!r}")
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    centre = len(a) * len(b) / 2

    def u_of_a(x, y):  # pairs (x_i, y_j) with x_i > y_j, ties counting a half: large when a lies above b
        return mannwhitneyu(x, y, method="asymptotic").statistic

    def distance_from_centre(x, y):  # |U - n_a n_b / 2|: large for either ordering
        return abs(u_of_a(x, y) - centre)

    statistic = distance_from_centre if alternative == "two-sided" else u_of_a
    return float(permutation_test((a, b), statistic, permutation_type="independent",
                                  n_resamples=np.inf, alternative="greater").pvalue)


def separation_everywhere(pairs) -> tuple[int, float] | None:
    """Whether one learner's seeds lie above (+1) or below (-1) every seed of another on every task at once, and the
    exact probability of that under the null: on each task the two sets' seeds are one distribution, so every split
    of the pooled seeds into sets of their sizes is equally likely, independently across tasks. ``pairs``: per task,
    (seeds of A, seeds of B). Complete separation in a given direction on a task has probability 1 / C(n + m, n);
    in one common direction on every task, p = 2 prod_k 1 / C(n_k + m_k, n_k) (two-sided): 0.10 on one task with
    three seeds against three, 0.005 on two. None when some task's seeds overlap or tie, or the directions differ.
    The criterion must be fixed before the runs, as chapter 6's is: chosen after seeing them, p means nothing."""
    from math import comb

    directions, p_one_way = set(), 1.0
    for a, b in pairs:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if a.size == 0 or b.size == 0:
            raise ValueError("each task needs seeds on both sides")
        if a.min() > b.max():
            directions.add(1)
        elif b.min() > a.max():
            directions.add(-1)
        else:
            return None
        p_one_way /= comb(a.size + b.size, a.size)
    if len(directions) != 1:
        return None
    return directions.pop(), 2 * p_one_way


def iqm_difference_interval(a: SeedStatistics, b: SeedStatistics, confidence: float = CONFIDENCE,
                            n_resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap interval for IQM(a) - IQM(b), resampling each side's seeds with replacement on its own
    (two independent sets of runs). Needs two seeds a side. With three seeds a side it is anti-conservative: for
    normal seeds a simulation puts its coverage of the true difference near 80%, not the nominal 95%, and it lies well
    inside the seeds' own extremes (a's worst minus b's best, a's best minus b's worst), which both resamples reach
    together only once in 729 draws. It describes the spread; it excludes nothing."""
    if a.n_seeds < 2 or b.n_seeds < 2:
        raise ValueError(f"a bootstrap interval needs at least 2 seeds a side, got {a.n_seeds} and {b.n_seeds}")
    rng = np.random.default_rng(seed)
    draws = [trim_mean(rng.choice(np.asarray(side.returns), size=(n_resamples, side.n_seeds)), 0.25, axis=1)
             for side in (a, b)]
    low, high = np.percentile(draws[0] - draws[1], [50 * (1 - confidence), 50 * (1 + confidence)])
    return float(low), float(high)
