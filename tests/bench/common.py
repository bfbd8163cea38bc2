"""Benchmark figures: every bench module returns a list of Figure; `make bench` prints one
table of them all and writes it to the output folder. Figures are printed, never asserted.

A figure with a target is a ratio to a reference measured in the same run on the same machine
(`reference` says what it is divided by), timed interleaved with it (A B A B ...: `interleave`),
so that a slower or busier machine slows both sides alike. `spread` is the range of the
per-round ratios (their 25th to 75th percentile) over the repeats. Absolute times are in the
table as information (no target). The few targets that only make sense in absolute terms are
ratios to the calibration's pure-Python unit (tests/bench/calibration.py).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Figure:
    name: str
    measured: float
    unit: str
    target: float | None = None
    better: str = "lower"  # "lower": measured <= target passes; "higher": >= passes
    note: str = ""
    reference: str = ""
    """What `measured` is a ratio to ('' for an absolute figure, given as information)."""
    spread: tuple[float, float] | None = None
    """The 25th-75th percentile of the per-round ratios (or samples), same unit."""

    def __post_init__(self) -> None:
        if self.target is not None and not self.reference:
            raise ValueError(f"{self.name}: a target needs a reference measured in the same run")

    @property
    def ok(self) -> bool | None:
        if self.target is None:
            return None
        return (
            self.measured <= self.target if self.better == "lower" else self.measured >= self.target
        )

    def as_dict(self) -> dict:
        return {**asdict(self), "ok": self.ok}


def samples_ms(fn: Callable[[], object], n: int, warmup: int = 10) -> list[float]:
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def median(xs: list[float]) -> float:
    return statistics.median(xs)


def p99(xs: list[float]) -> float:
    return quantile(xs, 0.99)


def quantile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def iqr(xs: list[float]) -> tuple[float, float]:
    return quantile(xs, 0.25), quantile(xs, 0.75)


@dataclass
class Timings:
    """What `interleave` measured: every call's time (ms) per variant, and per round the
    median of each variant's calls in that round."""

    calls: dict[str, list[float]]
    rounds: dict[str, list[float]]
    reps: dict[str, int]
    """How many times each variant ran per timed call (see interleave)."""

    def median(self, name: str) -> float:
        return median(self.calls[name])

    def p99(self, name: str) -> float:
        return p99(self.calls[name])

    def ratio(self, a: str, b: str, scale: float = 1.0) -> tuple[float, tuple[float, float]]:
        """(median, spread) over the rounds of a's round median over b's, times scale."""
        per = [scale * x / y for x, y in zip(self.rounds[a], self.rounds[b])]
        return median(per), iqr(per)


def interleave(
    variants: dict[str, Callable[[], object]],
    rounds: int,
    per_round: int,
    warmup: int = 2,
    balance_ms: float = 200.0,
) -> Timings:
    """Time the variants call by call in turn (A B C A B C ..., the order turning every call
    so none always runs first), `per_round` calls each per round, `rounds` rounds; times are
    per call of the variant (ms).

    Balanced: a variant much shorter than the longest is repeated within one timed call
    until it lasts about as long (up to balance_ms), and its time divided back. On a shared
    machine a call of 0.3 ms is seldom preempted and one of 8 ms nearly always is: timed
    alone, the ratio of the two would measure the machine's load, not the code."""
    names = list(variants)
    first: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(max(warmup, 3)):
        for n in names:
            t0 = time.perf_counter()
            variants[n]()
            first[n].append((time.perf_counter() - t0) * 1e3)
    typical = {n: max(median(first[n]), 1e-4) for n in names}
    longest = max(typical.values())
    reps = {
        n: max(1, int(round(min(longest, max(balance_ms, typical[n])) / typical[n]))) for n in names
    }
    calls: dict[str, list[float]] = {n: [] for n in names}
    per: dict[str, list[float]] = {n: [] for n in names}
    k = 0
    for _ in range(rounds):
        this: dict[str, list[float]] = {n: [] for n in names}
        for _ in range(per_round):
            order = names[k % len(names) :] + names[: k % len(names)]
            k += 1
            for n in order:
                fn, r = variants[n], reps[n]
                t0 = time.perf_counter()
                for _ in range(r):
                    fn()
                this[n].append((time.perf_counter() - t0) * 1e3 / r)
        for n in names:
            calls[n] += this[n]
            per[n].append(median(this[n]))
    return Timings(calls, per, reps)


def ratio_figure(
    name: str,
    t: Timings,
    a: str,
    b: str,
    *,
    reference: str,
    target: float | None = None,
    better: str = "lower",
    note: str = "",
    scale: float = 1.0,
    invert: bool = False,
) -> Figure:
    """Figure of a/b (or b/a with invert: a speed-up) from interleaved timings."""
    value, spread = t.ratio(b, a, scale) if invert else t.ratio(a, b, scale)
    return Figure(name, value, "x", target, better, note, reference=reference, spread=spread)


def calibrated_figure(
    name: str,
    values_ms: list[float],
    units_ms: list[float],
    target_ms: float | None,
    note: str = "",
    pooled: list[list[float]] | None = None,
    q: float = 0.99,
) -> Figure:
    """A time whose target only makes sense in absolute terms, checked against the calibration:
    each value over the calibration unit timed next to it (tests/bench/calibration.py), the
    target the absolute one over the unit on the reference machine. `measured` is in units
    (the median over rounds; with `pooled`, every round's samples over that round's unit,
    pooled, at quantile q); the note gives what that is on the reference machine."""
    from tests.bench.calibration import REFERENCE_UNIT_MS, UNIT_ADDITIONS

    per = [v / u for v, u in zip(values_ms, units_ms)]
    if pooled is None:
        value = median(per)
    else:
        value = quantile([x / u for xs, u in zip(pooled, units_ms) for x in xs], q)
    said = f"{value * REFERENCE_UNIT_MS:.3g} ms on the reference machine"
    if target_ms is not None:
        said += f", target {target_ms:g} ms there"
    return Figure(
        name,
        value,
        "x",
        None if target_ms is None else target_ms / REFERENCE_UNIT_MS,
        "lower",
        f"{note}; {said}" if note else said,
        reference=f"calibration unit ({UNIT_ADDITIONS:,} pure-Python additions, timed in turn)",
        spread=iqr(per) if len(per) > 1 else None,
    )


def start_module(module: str, endpoint: str, *args: str, **kwargs) -> subprocess.Popen:
    """`python -m module --connect endpoint *args --log-level WARNING`, from the repository's
    root with the services' environment (tests/conftest.service_env; `env` adds to it): one
    process of a benchmark's live stack, a service or a peer. Other keywords go to Popen."""
    from tests.conftest import ROOT, service_env

    env = service_env(endpoint, **kwargs.pop("env", {}))
    argv = [sys.executable, "-m", module, "--connect", endpoint, *args, "--log-level", "WARNING"]
    return subprocess.Popen(argv, cwd=ROOT, env=env, **kwargs)


def stop(procs, router) -> None:
    """End a benchmark's service processes (each asked, then waited for) and its router."""
    for p in procs:
        p.terminate()
    for p in procs:
        p.wait(15)
    router.stop()
