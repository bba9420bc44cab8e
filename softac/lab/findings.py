"""The findings: every comparison the run plan (book/runs.toml) declared before its runs, read on the committed
results. ``softac runs hypotheses`` prints them with their core-hours; the website's Findings page shows them to
readers. Above the plan (softac.lab.runs), the committed results' readers (softac.lab.results) and the statistics
(softac.lab.stats), which it reads; only the command line and the website read it. Those imports are made
where they are used: the command line imports this module to build its parser, and SciPy takes a second."""
from __future__ import annotations

from pathlib import Path



def _run_keys(h) -> set[str]:
    """The keys of every run a declared comparison reads, both arms."""
    return {key for arm in (h.a, h.b) for by_seed in arm.runs.values() for key in by_seed.values()}


def _core_hours(plan, keys, experiments) -> tuple[float, float | None, bool]:
    """What the runs ``keys`` took (their committed metadata's core-hours) and what ``experiments`` still need (None:
    some of it has no price yet), and whether some of that price is a guess."""
    from softac.lab.results import experiment_state
    from softac.lab.runs import published_meta

    spent = sum((published_meta(plan.runs[key], plan.results_root) or {}).get("core_hours") or 0.0 for key in keys)
    states = [experiment_state(plan, e) for e in sorted(experiments)]
    left = None if any(s.core_hours_left is None for s in states) else sum(s.core_hours_left for s in states)
    return spent, left, any(s.guessed for s in states)


def hypotheses_rows(plan) -> list[dict]:
    """One row per declared comparison of the plan (``softac runs hypotheses``, the website's Findings page): its
    chapter and declaration date, the direction, the scores in, its state (pending, decided, not decided at its
    alpha), the declared test's p, each task's IQM difference A - B (with its 95% interval from INTERVAL_SEEDS
    seeds a side; fewer give an interval that says little) and P(A > B) on that task, the mean P(A > B) over tasks
    with its interval, and the core-hours its arms' committed runs took (their metadata's; a kept_share test's
    sweep not included) and their experiments still need (priced as ``softac runs status`` prices them, from the
    committed metadata; '~' where some of it is a guess). ``shares`` names the comparisons that read some of the
    same runs: their core-hours overlap and must not be summed."""
    from softac.lab.stats import INTERVAL_SEEDS, _number, probability_of_improvement, read_hypothesis

    keys_of = {name: _run_keys(h) for name, h in plan.hypotheses.items()}
    experiments_of = {name: set(h.a.experiments + h.b.experiments) for name, h in plan.hypotheses.items()}
    rows = []
    for name, h in plan.hypotheses.items():
        reading = read_hypothesis(plan, name)
        c = reading.comparison
        spent, left, guessed = _core_hours(plan, keys_of[name], experiments_of[name])
        guess = "~" if guessed and left else ""
        a_in, b_in = reading.seeds_in
        cells = []
        for task in h.tasks if c is not None else ():
            a, b = (list(side.values()) for side in reading.scores[task])
            cell = f"{task} {_number(c.difference[task])}"
            if min(len(a), len(b)) >= INTERVAL_SEEDS:
                low, high = c.difference_interval[task]
                cell += f" [{_number(low)}, {_number(high)}]"
            cells.append(f"{cell}, P {probability_of_improvement(a, b):.2f}")
        low_p, high_p = c.probability_interval if c is not None else (None, None)
        few = c is not None and min(min(len(side) for side in reading.scores[t]) for t in h.tasks) < INTERVAL_SEEDS
        mean_p = "" if c is None else f"{c.probability:.2f}" + ("" if few else f" [{low_p:.2f}, {high_p:.2f}]")
        rows.append({
            "hypothesis": name, "chapter": h.chapter, "declared": h.declared,
            "direction": "A above B" if h.alternative == "greater" else "A below B",
            "scores in": f"{a_in} v {b_in} of {reading.seeds_declared}",
            "state": "pending" if c is None else "decided" if reading.decided else "not decided",
            "p": "" if c is None else f"{c.p:.3g}",
            "A - B [95%], P(A > B) per task": "; ".join(cells),
            "mean P(A > B) [95%]": mean_p,  # no interval from fewer than INTERVAL_SEEDS a side, as per task
            "core-h spent": f"{spent:.1f}",
            "core-h left": "?" if left is None else f"{guess}{left:.1f}",
            "shares": ", ".join(other for other in plan.hypotheses if other != name
                                and (keys_of[other] & keys_of[name] or experiments_of[other] & experiments_of[name]))})
    return rows


def hypotheses_core_hours(plan) -> tuple[float, float | None]:
    """The core-hours all declared comparisons' runs took and their experiments still need, each run and each
    experiment counted once (the rows of ``hypotheses_rows`` overlap); None: some of it has no price yet."""
    keys = set().union(*(_run_keys(h) for h in plan.hypotheses.values()))
    experiments = {e for h in plan.hypotheses.values() for e in h.a.experiments + h.b.experiments}
    spent, left, _ = _core_hours(plan, keys, experiments)
    return spent, left


def arm_description(h, arm) -> str:
    """An arm as the Findings page and ``softac runs hypotheses`` name it: its label and the step it is read at."""
    return f"{arm.label} (read at {arm.step or h.step:,} steps)"


def findings_page(plan_path: Path, results_root: Path, chapter_pages: dict[int, str]) -> str:
    """Every comparison the run plan declared before its runs, as it stands on the committed results: the rows of
    ``softac runs hypotheses`` (less its core-hours) with each chapter number linked to its page, then each claim
    with its arms, test and note. ``chapter_pages``: chapter number -> its page's docname (softac.lab.site's)."""
    from softac.lab.runs import load_plan
    from softac.lab.stats import INTERVAL_SEEDS, markdown_table

    plan = load_plan(plan_path, results_root)
    pages = chapter_pages
    shown = ("direction", "scores in", "state", "p", "A - B [95%], P(A > B) per task", "mean P(A > B) [95%]")
    rows = []
    for row in hypotheses_rows(plan):
        number = row["chapter"]
        link = f"[{number}]({pages[number]}.py)" if number in pages else str(number)
        rows.append({"comparison": f"`{row['hypothesis']}`", "chapter": link, **{k: row[k] for k in shown}})
    levels = sorted({h.alpha for h in plan.hypotheses.values()})
    level = f"{levels[0]:.0%}" if len(levels) == 1 else "its declared alpha"
    claims = []
    for name, h in plan.hypotheses.items():
        claims.append(f"* `{name}` (chapter {h.chapter}, declared {h.declared}): {h.claim}. A is "
                      f"{arm_description(h, h.a)}; B is {arm_description(h, h.b)}. Measure: "
                      f"{h.measure.replace('_', ' ')}; {h.seeds_per_arm} seeds a side on each of {len(h.tasks)} "
                      f"{'perturbations' if h.measure == 'kept_share' else 'robot(s)'}; one-sided, "
                      f"{'A above B' if h.alternative == 'greater' else 'A below B'}, alpha {h.alpha}.")
        if h.note:
            claims.append(f"  *Declared with it:* {' '.join(h.note.split())}")
    return "\n".join([
        "# Findings: the comparisons fixed before their runs", "",
        "Each comparison below was written into the run plan (`book/runs.toml`) before any of its new runs started:",
        "the claim in one sentence, its two arms, the measure and the step, the direction, the test and the seeds.",
        "Some arms also pool runs committed earlier; each such comparison says so in its note below. A comparison",
        "reads *pending* until every declared run is committed. Then a one-sided rank test in the declared direction",
        f"*decides* it (rejects \"no difference\" at {level}) or does not. Each test stands alone: there is no",
        "correction for testing several. Chapter 5 explains the test, the interquartile mean (IQM) and its interval.",
        "A - B is A's IQM minus B's on each robot (or perturbation), with its 95% bootstrap interval from",
        f"{INTERVAL_SEEDS} seeds a side (fewer give an interval that says little, and none is shown). P(A > B) is the",
        "chance that a random run of A ends above a random run of B on the same robot; the mean is over robots.",
        "This page is built from the plan and the committed results, like `softac runs hypotheses`.", "",
        markdown_table(rows), "", "## The claims", "", *claims, ""])


def add_cli(runs_actions):
    """``softac runs hypotheses``, added to the ``softac runs`` actions that softac.lab.runs.add_cli returns."""
    h = runs_actions.add_parser("hypotheses",
                                help="every declared comparison: seeds in, verdict, p, difference, core-hours")
    h.add_argument("--plan", default=None, help="the plan file (default book/runs.toml)")
    h.add_argument("--results", default=None, help="the results folder (default book/results)")
    h.set_defaults(func=_cli_hypotheses)


def _cli_hypotheses(args) -> int:
    from softac.lab.runs import _cli_plan
    from softac.lab.stats import markdown_table

    plan = _cli_plan(args)
    print(markdown_table(hypotheses_rows(plan)))
    spent, left = hypotheses_core_hours(plan)
    print(f"\nall of them, each run and experiment counted once: {spent:.1f} core-hours spent, "
          + ("left unknown" if left is None else f"about {left:.1f} left") + " (the rows overlap where 'shares' says)")
    print("\nThe claims, each as declared (no correction for testing several):")
    for name, h in plan.hypotheses.items():
        print(f"  {name}: {h.claim}. A = {arm_description(h, h.a)}; B = {arm_description(h, h.b)}; "
              f"{h.measure.replace('_', ' ')}, "
              f"{h.test} test, one-sided ({'A above B' if h.alternative == 'greater' else 'A below B'}), alpha "
              f"{h.alpha}, {h.seeds_per_arm} seeds a side on each of {len(h.tasks)} task(s)"
              + (f"\n    note: {' '.join(h.note.split())}" if h.note else ""))
    return 0
