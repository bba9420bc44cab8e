"""How many CPU threads torch should use while training, chosen by measuring, and chosen again as the machine changes.

One SAC update at the book's sizes is ~570 small operations. With two threads each operation ends at a barrier
where one thread waits for the other; when another process holds a core, that partner thread is descheduled and
every barrier waits a whole scheduler slice. On a busy 2-core machine two threads made an update 8x slower than
one (382.6 against 46.1 ms), while on an idle one two threads are ~1.6x faster (5.7 against 9.1 ms). No count is
right for both, and the load can change mid-run, so ``ThreadTuner`` keeps measuring: every ``period`` training
steps it times a short window at each candidate count and trains the rest of the period at the faster one.
``benchmarks/threads.py`` measures it against the fixed choices, idle and busy, in one run.

Changing the count must change no result, or a seed would no longer repeat its run (the tuner's choices depend on
the load). On this book's AMD EPYC torch's CPU kernels split the work across threads without changing any
element's arithmetic: a run is bit-identical at one and two threads, switching or not. That is a property of a CPU
and its BLAS, not a law, so ``same_bits_at_every_count`` checks it on the machine at hand, and training tunes only
where it holds (tests/test_threads.py checks both).
"""
from __future__ import annotations

import copy
import os
import time

import torch


def available_cores() -> int:
    """Cores this process may run on (the affinity mask; a container's limit shows there, not in os.cpu_count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def parse_threads(text: str) -> int | None:
    """``--threads`` on the command line: "auto" (None: ThreadTuner) or a whole number of at least 1."""
    if text == "auto":
        return None
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"expected 'auto' or a whole number of threads, got {text!r}") from None
    if value < 1:
        raise ValueError(f"the thread count must be at least 1, got {value}")
    return value


def _same_bits_at_every_count(probe, counts: tuple[int, ...]) -> bool:
    """Whether ``probe()`` (a forward and backward pass, returning its output and gradients) gives the same bits at
    every thread count in ``counts``. torch's count is put back afterwards."""
    before = torch.get_num_threads()
    results = []
    try:
        for count in counts:
            torch.set_num_threads(count)
            results.append(probe())
    finally:
        torch.set_num_threads(before)
    return all(torch.equal(a, b) for other in results[1:] for a, b in zip(results[0], other))


def same_bits_at_every_count(sizes: tuple[int, ...], batch: int, counts: tuple[int, ...]) -> bool:
    """Whether a forward and backward pass through a ReLU network of these layer sizes, on a batch of this size,
    gives the same bits at every thread count in ``counts``: the products a training step is made of."""
    generator = torch.Generator().manual_seed(0)
    weights = [torch.randn(n_in, n_out, generator=generator) / n_in ** 0.5 for n_in, n_out in zip(sizes, sizes[1:])]
    x = torch.randn(batch, sizes[0], generator=generator)

    def probe():
        params = [w.clone().requires_grad_() for w in weights]
        h = x
        for w in params:
            h = torch.relu(h @ w)
        h.square().mean().backward()
        return [h.detach()] + [p.grad for p in params]

    return _same_bits_at_every_count(probe, counts)


def same_encoder_bits_at_every_count(encoder: torch.nn.Module, pixel_shape: tuple[int, ...], batch: int,
                                     counts: tuple[int, ...]) -> bool:
    """``same_bits_at_every_count`` for a convolutional encoder (softac.pixels.Encoder): a forward and backward pass
    of a copy of it on one batch of random frames."""
    pixels = torch.randint(0, 256, (batch, *pixel_shape), dtype=torch.uint8, generator=torch.Generator().manual_seed(0))

    def probe():
        clone = copy.deepcopy(encoder)
        features = clone(pixels)
        features.square().mean().backward()
        return [features.detach()] + [p.grad for p in clone.parameters()]

    return _same_bits_at_every_count(probe, counts)


class ThreadTuner:
    """Times ``window`` steps at each candidate thread count at the start of every ``period`` steps, then runs the
    rest of the period at the count whose median step was fastest. ``tuner.run(step)`` calls ``step()`` once.

    The cost is the probe at the slower count: with the defaults (window 20, period 2,000) at most 1% of the steps
    run at the wrong count, each at most 8x slower in the busy case above, an overhead of under 8% of a period
    (and well under 1% when idle). Only steps that ``timed(step)`` says are learning steps are probed, since the
    random warm-up costs the same at any count.

    A short probe can mislead: on a busy machine two spinning threads can run fast for a fraction of a second and
    collapse only once the scheduler has charged them for it (benchmarks/threads.py measured a probe of 24 ms a step,
    then 130 ms for the rest of the period). So the tuner keeps timing the chosen count, and when ``window`` steps in
    a row have a median over ``slack`` times its probe's, it takes that median as the count's cost and switches to
    the count that is now the fastest, until the next probe."""

    def __init__(self, candidates: tuple[int, ...] | None = None, period: int = 2000, window: int = 20,
                 slack: float = 2.0):
        cores = available_cores()
        self.candidates = tuple(candidates) if candidates else tuple(sorted({1, cores}))
        if not self.candidates or min(self.candidates) < 1:
            raise ValueError(f"candidates must be thread counts >= 1, got {candidates!r}")
        if window < 1 or period < window * len(self.candidates):
            raise ValueError(f"period ({period}) must hold a window ({window}) at each of {self.candidates}")
        if not slack > 1:
            raise ValueError(f"slack must be above 1, got {slack!r}")
        self.period, self.window, self.slack = period, window, slack
        self.chosen = torch.get_num_threads() if torch.get_num_threads() in self.candidates else self.candidates[-1]
        self.history: list[tuple[int, dict[int, float]]] = []  # (step, {threads: median seconds}) per probe or switch
        self._steps, self._times = 0, {}
        self._medians: dict[int, float] = {}  # the latest cost of each count: its probe's, or what it ran at since
        self._running: list[float] = []  # the chosen count's step times since the probe or the last check

    def run(self, step, learning: bool = True):
        """One training step under the tuner. ``learning``: whether this step updates (only those are probed)."""
        if not learning or len(self.candidates) == 1:
            return step()
        phase = self._steps % self.period
        self._steps += 1
        probing = phase < self.window * len(self.candidates)
        if not probing:
            start = time.perf_counter()
            result = step()
            self._watch(time.perf_counter() - start)
            return result
        threads = self.candidates[phase // self.window]
        torch.set_num_threads(threads)
        start = time.perf_counter()
        result = step()
        self._times.setdefault(threads, []).append(time.perf_counter() - start)
        if phase == self.window * len(self.candidates) - 1:  # the probe is over: choose and keep it
            medians = {t: sorted(v)[len(v) // 2] for t, v in self._times.items()}
            self.chosen = min(medians, key=medians.get)
            self.history.append((self._steps, medians))
            self._times, self._medians, self._running = {}, dict(medians), []
        torch.set_num_threads(self.chosen)
        return result

    def _watch(self, seconds: float):
        """Between probes: if the chosen count's last ``window`` steps ran ``slack`` times slower than its probe said,
        record what it costs now and switch to the count now fastest (the other counts keep their probe's cost)."""
        if not self._medians:
            return
        self._running.append(seconds)
        if len(self._running) < self.window:
            return
        median, self._running = sorted(self._running)[len(self._running) // 2], []
        if median > self.slack * self._medians[self.chosen]:
            self._medians[self.chosen] = median
            self.chosen = min(self._medians, key=self._medians.get)
            self.history.append((self._steps, dict(self._medians)))
            torch.set_num_threads(self.chosen)
