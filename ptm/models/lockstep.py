"""Tasks stepped side by side, their network products answered in batches.

`in_lockstep` runs each task in a greenlet of its own, one at a time, in order. A task that needs a product
(`product`: a folded head's layers, say) pauses there. Once every task has paused or ended, the kind of
product (a key within a cohort) that most tasks wait for is computed once over all their rows, in the order
they asked, and each of them goes on with its own rows of the answer until it pauses again; then the most
awaited kind again. Tasks that alternate between kinds (a controller, then a reachability score) so gather
at each kind, rather than split among them. Navigation runs the episodes that share networks this way
(`ptm.experiments.navigation`): a head's product over a hundred rows costs about a third of a hundred
products of one row (docs/lab-notes/2026-12-24-speed.md).

A batched product's rows equal the rows computed alone only to within the last bit of a float64 sum, and
where two candidates tie exactly, that bit can decide between them (docs/choices.md, "Episodes in
lockstep"). So a task's answers are fixed by its cohort: the same tasks in the same cohorts give the same
bytes on any machine and worker count, and a cohort's answers do not depend on what other cohorts run
beside it. Outside `in_lockstep`, `product` computes at once.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import greenlet
import numpy as np

T = TypeVar("T")
LANES = 64  # tasks of one cohort in flight at once: a hundred rows a product gain most of what batching gives
Compute = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Request:
    """One task's rows for the product named `key`."""

    key: Hashable
    compute: Compute
    rows: np.ndarray


class _Lane(greenlet.greenlet):
    """A task's greenlet; `product` knows it is in lockstep by running in one."""


def product(key: Hashable, compute: Compute, rows: np.ndarray) -> np.ndarray:
    """`compute(rows)`: at once, or, inside a task of `in_lockstep`, batched with every other task's rows for the
    same `key` (one `compute` for all of them; `compute` must answer each row independently of the others)."""
    current = greenlet.getcurrent()
    if not isinstance(current, _Lane):
        return compute(rows)
    return current.parent.switch(Request(key, compute, rows))


@dataclass
class _Waiting:
    """The requests waiting for their products, by (cohort, key) in the order first asked."""

    requests: dict[Hashable, list[tuple[int, Request]]] = field(default_factory=dict)

    def add(self, index: int, cohort: Hashable, request: Request) -> None:
        self.requests.setdefault((cohort, request.key), []).append((index, request))

    def largest(self) -> list[tuple[int, Request]]:
        """The most numerous kind of waiting request (the first asked of equals), taken out."""
        key = max(self.requests, key=lambda kind: len(self.requests[kind]))
        return self.requests.pop(key)


def _answers(requests: Sequence[tuple[int, Request]]) -> list[tuple[int, np.ndarray]]:
    """One product over every request's rows, split back into each request's own answer."""
    sizes = [len(request.rows) for _, request in requests]
    answer = requests[0][1].compute(np.concatenate([request.rows for _, request in requests]))
    bounds = np.cumsum([0, *sizes])
    return [(index, answer[bounds[at] : bounds[at + 1]]) for at, (index, _) in enumerate(requests)]


def in_lockstep(
    tasks: Sequence[Callable[[], T]], cohorts: Sequence[Hashable] | None = None, width: int = LANES
) -> list[T]:
    """Each task's result, in order, the tasks run side by side with their `product`s batched among the tasks
    of the same cohort (`cohorts[i]`: task i's; default: one cohort), at most `width` tasks of a cohort at a
    time (the next in order starts as one ends), so that the rows waiting at once stay within memory. A task's
    exception is raised here, and the other tasks are dropped."""
    cohort_of = list(cohorts) if cohorts is not None else [0] * len(tasks)
    queued: dict[Hashable, deque[int]] = {}
    for index, cohort in enumerate(cohort_of):
        queued.setdefault(cohort, deque()).append(index)
    lanes: dict[int, _Lane] = {}
    results: list[Any] = [None] * len(tasks)
    ready: deque[tuple[int, tuple[np.ndarray, ...]]] = deque()  # lanes to resume, with their answers
    waiting = _Waiting()

    def start_next(cohort: Hashable) -> None:
        if queued[cohort]:
            index = queued[cohort].popleft()
            lanes[index] = _Lane(tasks[index])
            ready.append((index, ()))  # a lane starts with no answer

    def run_ready() -> None:
        while ready:
            index, answer = ready.popleft()
            outcome = lanes[index].switch(*answer)
            if lanes[index].dead:
                results[index] = outcome
                del lanes[index]
                start_next(cohort_of[index])
            else:
                waiting.add(index, cohort_of[index], outcome)

    for cohort in queued:
        for _ in range(width):
            start_next(cohort)
    run_ready()
    while waiting.requests:
        ready.extend((index, (answer,)) for index, answer in _answers(waiting.largest()))
        run_ready()
    return results
