"""Chapter 5's tables and headlines: the seeds beside two policies that learn nothing, softac beside Stable-Baselines3,
and softac beside the published record. The package computes (softac.lab.stats, softac.lab.results); the chapter
speaks, and these are its words. Seeds are shown as chapter 5's box says: below eight a side, "mean (worst to best)"
(softac.lab.stats.seeds_cell)."""
from __future__ import annotations

import numpy as np
from IPython.display import Markdown

from softac.lab.results import PUBLISHED, SOURCES, published_value
from softac.lab.stats import (
    INTERVAL_SEEDS,
    markdown_table,
    probability_of_improvement,
    rank_test_p,
    seeds_cell,
)


class Table(Markdown):
    """Markdown (a table, a headline): rendered in a notebook and on the site, printed as its text anywhere else."""

    def __repr__(self) -> str:
        return self.data


def short(env_id: str) -> str:
    """ "Hopper-v5" -> "Hopper"."""
    return env_id.split("-v")[0]


def listing(names: list[str]) -> str:
    """["a"] -> "a"; ["a", "b", "c"] -> "a, b and c"."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def at_step(run: dict | None, step: int) -> np.ndarray:
    """The returns of the seeds of ``run`` (as ``Plan.results`` gives one robot's) that have reached ``step``."""
    if run is None:
        return np.array([])
    where = np.flatnonzero(run["steps"] == step)
    if len(where) == 0:
        return np.array([])
    values = run["returns"][:, where[0]]
    return values[np.isfinite(values)]


def number(x: float) -> str:
    """A return in a table: whole numbers from 100 up, as softac.lab.stats.seeds_cell writes them."""
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.1f}" if abs(x) >= 1 else f"{x:.2f}"


def seeds(values, interval: bool = True) -> str:
    """One learner's cell: seeds_cell's "mean (worst to best)" (or, from eight seeds, "IQM [95% interval]"), then
    how many seeds; "not run yet" for none. ``interval=False``: the range whatever the count (in a comparison whose
    other side has fewer than eight seeds, both sides are shown alike)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return "not run yet"
    if values.size == 1:
        return f"{number(values[0])}, 1 seed"
    if interval:
        cell = seeds_cell(values)
    else:
        cell = f"{number(values.mean())} ({number(values.min())} to {number(values.max())})"
    return f"{cell}, {values.size} seeds"


# ---------------------------------------------------------------------------------- two policies that learn nothing
def baseline_rows(robots, learners: dict, random_returns: dict, zero_returns: dict, step: int = 100_000) -> list[dict]:
    """Table 5.1: per robot, the best of five episodes of uniformly random actions and of zero torque, and each
    learner's seeds at ``step`` with how many score above the best zero-torque episode. ``learners``: name ->
    results ({env_id: run})."""
    rows = []
    for env_id in robots:
        best_zero = max(zero_returns[env_id])
        row = {"robot": short(env_id), "random actions (best of 5)": f"{max(random_returns[env_id]):,.0f}",
               "zero torque (best of 5)": f"{best_zero:,.0f}"}
        for name, results in learners.items():
            values = at_step(results.get(env_id), step)
            row[f"{name} at {step // 1000}k"] = seeds(values)
            above = f"{int((values > best_zero).sum())} of {values.size}" if values.size else "-"
            row[f"{name}: above zero torque"] = above
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------------------------- the published record
def against_mark(values, mark: str) -> tuple[str, str]:
    """Where seeds' mean lies against a published figure: (kind, words). kind is "below" or "above" (the mean's
    side; "level" if equal), words give the gap as a share of the figure, e.g. "27% below"; "one seed" if a single
    seed (its mean is that seed alone, not compared)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return "one seed", "one seed: not compared"
    value, mean = published_value(mark), float(values.mean())
    share = (mean - value) / abs(value)
    kind = "above" if share > 0 else "below" if share < 0 else "level"
    return kind, f"{abs(share):.0%} {kind}" if kind != "level" else "level with it"


def gap(values, mark: str) -> float:
    """(mean of the seeds - the published figure) / |figure|: negative below it."""
    value = published_value(mark)
    return (float(np.mean(values)) - value) / abs(value)


def record_rows(robots, planned, softac: dict, sb3: dict) -> list[dict]:
    """Table 5.4: each (robot, step) that the chapter runs or that Spinning Up publishes at 100k or 300k, with
    softac's and SB3's seeds there, Spinning Up's figure and where softac's seeds lie against it. ``planned``:
    the (env_id, step) pairs of the chapter's experiments."""
    marks = spinning_up_marks()
    pairs = sorted(set(marks) | set(planned), key=lambda pair: (pair[1], robots.index(pair[0])))
    rows = []
    for env_id, step in pairs:
        ours, theirs = at_step(softac.get(env_id), step), at_step(sb3.get(env_id), step)
        mark = marks.get((env_id, step))
        where = "-" if mark is None or ours.size == 0 else against_mark(ours, mark)[1]
        rows.append({"robot": short(env_id), "steps": f"{step // 1000}k", "softac SAC": seeds(ours),
                     "SB3 SAC": seeds(theirs), "Spinning Up": mark or "-", "softac's mean against it": where})
    return rows


def spinning_up_marks() -> dict[tuple[str, int], str]:
    """{(env_id, step): Spinning Up's figure} at the steps it publishes."""
    return {(env_id, step): mark for (source, env_id, step), mark in PUBLISHED.items() if source == "Spinning Up"}


def record_kinds(robots, softac: dict) -> dict[tuple[str, int], str]:
    """{(env_id, step): against_mark's kind} for every Spinning Up figure that softac's seeds have reached."""
    kinds = {}
    for (env_id, step), mark in spinning_up_marks().items():
        values = at_step(softac.get(env_id), step)
        if values.size:
            kinds[(env_id, step)] = against_mark(values, mark)[0]
    return dict(sorted(kinds.items(), key=lambda kv: (kv[0][1], robots.index(kv[0][0]))))


KIND_ORDER = ("below", "above", "level", "one seed")
KIND_WORDS = {"below": "below {figure} on {robots}", "above": "above {figure} on {robots}",
              "level": "level with {figure} on {robots}", "one seed": "one seed only on {robots}"}


def record_headline(robots, softac: dict) -> str:
    """One sentence per step count: on which robots the mean of softac's seeds lies below or above Spinning Up's
    figure."""
    kinds = record_kinds(robots, softac)
    if not kinds:
        return "No softac run has reached a step that Spinning Up publishes: nothing is compared yet."
    sentences = []
    for step in sorted({step for _, step in kinds}):
        by_kind: dict[str, list[str]] = {}
        for (env_id, s), kind in kinds.items():
            if s == step:
                by_kind.setdefault(kind, []).append(short(env_id))
        parts = [KIND_WORDS[kind].format(figure="Spinning Up's figure" if not parts_so_far else "it",
                                         robots=listing(by_kind[kind]))
                 for parts_so_far, kind in enumerate(k for k in KIND_ORDER if k in by_kind)]
        joined = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + ", and " + parts[-1]
        sentences.append(f"At {step // 1000}k steps the mean of softac's seeds lies {joined}.")
    return " ".join(sentences)


def later_record_rows(robots) -> list[dict]:
    """Table 5.5: the published figures at 1M steps and beyond, which this chapter does not run to."""
    later = [(env_id, step, source, mark) for (source, env_id, step), mark in PUBLISHED.items() if step >= 1_000_000]
    later.sort(key=lambda row: (robots.index(row[0]), row[1], row[2]))
    return [{"robot": short(env_id), "steps": f"{step / 1e6:g}M", "return": mark, "source": source}
            for env_id, step, source, mark in later]


def sources_note() -> str:
    """Each source's conditions, as a Markdown list."""
    return "\n".join(f"* **{name}**: {conditions}." for name, conditions in SOURCES.items())


# ---------------------------------------------------------------------------------------------- softac against SB3
def arm_values(reading, task: str) -> tuple[np.ndarray, np.ndarray]:
    """A declared comparison's seeds in so far on one robot: (A's, B's) returns at its step."""
    a, b = reading.scores[task]
    return np.array(list(a.values()), dtype=float), np.array(list(b.values()), dtype=float)


def overlap(a, b) -> bool:
    """Whether two sets of seeds overlap: neither lies wholly above the other."""
    return bool(len(a) and len(b) and a.max() >= b.min() and b.max() >= a.min())


def so_far_rows(reading) -> list[dict]:
    """Table 5.2: a declared comparison's seeds in so far, robot by robot, both sides shown alike (the range until
    both have eight seeds)."""
    h = reading.hypothesis
    rows = []
    for task in h.tasks:
        a, b = arm_values(reading, task)
        interval = min(len(a), len(b)) >= INTERVAL_SEEDS
        both = bool(len(a) and len(b))
        rows.append({"robot": short(task), h.a.label: seeds(a, interval), h.b.label: seeds(b, interval),
                     f"P({h.a.label} > {h.b.label})" + ("" if reading.complete else " so far"):
                         f"{probability_of_improvement(a, b):.2f}" if both else "-",
                     "overlap": ("yes" if overlap(a, b) else "no") if both else "-"})
    return rows


def so_far_headline(reading) -> str:
    """A plain sentence on what the seeds in so far show, robot by robot."""
    h = reading.hypothesis
    ranges, apart, missing = [], [], []
    for task in h.tasks:
        a, b = arm_values(reading, task)
        if not (len(a) and len(b)):
            missing.append(short(task))
            continue
        ranges.append(f"on {short(task)} {h.a.label} {number(a.min())} to {number(a.max())}, {h.b.label} "
                      f"{number(b.min())} to {number(b.max())}")
        if not overlap(a, b):
            apart.append(f"every {h.a.label if a.min() > b.max() else h.b.label} seed lies above the other's on "
                         f"{short(task)}")
    compared = [short(t) for t in h.tasks if short(t) not in missing]
    if not compared:
        text = "No robot has seeds of both learners yet."
    elif not apart:
        robots = "both robots" if len(compared) == 2 else listing(compared)
        so_far = "The" if reading.complete else "So far the"
        text = f"{so_far} two learners' seeds overlap on {robots} ({'; '.join(ranges)})."
    else:
        text = f"{'' if reading.complete else 'So far '}{listing(apart)} ({'; '.join(ranges)})."
        text = text[0].upper() + text[1:]
    if missing:
        text += f" {listing(missing)}: one side has no seed yet."
    return text + (" The declared test has read all its seeds." if reading.complete
                   else f" The declared test waits for {h.seeds_per_arm} seeds a side.")


def three_a_side_row(env_id: str, softac, sb3) -> dict:
    """Table 5.4's row: chapter 5's own seeds of each learner on one robot, P(softac > SB3) as a count of the n x m
    pairs, and the exact rank test's p two-sided and one-sided each way (each one-sided p is honest only for a
    direction fixed before the runs, which these seeds' was not)."""
    softac, sb3 = np.asarray(softac, dtype=float), np.asarray(sb3, dtype=float)
    pairs = softac.size * sb3.size
    wins = probability_of_improvement(softac, sb3) * pairs
    return {"robot": short(env_id), "softac SAC": ", ".join(number(x) for x in sorted(softac)),
            "SB3 SAC": ", ".join(number(x) for x in sorted(sb3)),
            "P(softac > SB3)": f"{wins:g}/{pairs}", "p, two-sided": f"{rank_test_p(softac, sb3):.2f}",
            "p, softac above": f"{rank_test_p(softac, sb3, alternative='greater'):.2f}",
            "p, softac below": f"{rank_test_p(sb3, softac, alternative='greater'):.2f}"}


def declaration(plan, name: str) -> str:
    """The [[hypothesis]] table ``name`` as the run plan's file has it, comments and all."""
    text = plan.path.read_text()
    blocks = text.split("\n[[")
    for block in blocks:
        if block.startswith("hypothesis]]") and f'name = "{name}"' in block:
            lines = ("[[" + block).rstrip().splitlines()
            while lines and (not lines[-1].strip() or lines[-1].startswith("#")):
                lines.pop()  # the comments that introduce the next table
            return "\n".join(lines)
    raise KeyError(f"no [[hypothesis]] named {name!r} in {plan.path}")


def table(rows: list[dict], headline: str = "", caption: str = "") -> Table:
    """A headline, a Markdown table and a caption as one output."""
    parts = [headline, markdown_table(rows), caption]
    return Table("\n\n".join(part for part in parts if part))


def seed_label(seeds) -> str:
    """[0, 1, 2] -> "seeds 0-2"; [0] -> "seed 0"; [0, 2, 3] -> "seeds 0, 2, 3" (a legend's words, not a Python list)."""
    seeds = sorted(int(seed) for seed in seeds)
    if len(seeds) == 1:
        return f"seed {seeds[0]}"
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(str(seed) for seed in seeds)
