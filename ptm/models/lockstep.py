"""Tasks stepped side by side, their network products answered in batches.

`in_lockstep` runs each task in a greenlet of its own, one at a time, in order. A task that needs a product
(`product`: a folded head's layers, say) pauses there; once every task has paused or ended, each kind of
product is computed once over the rows of all tasks of one cohort that asked for it, in the tasks' order, and
each task goes on with its own rows of the answer. Navigation runs the episodes that share networks this way
(`ptm.experiments.navigation`): a head's product over a hundred rows costs about a third of a hundred
products of one row (docs/lab-notes/2026-12-24-speed.md).

A batched product's rows equal the rows computed alone only to within the last bit of a float64 sum, and
where two candidates tie exactly, that bit can decide between them (docs/choices.md, "Episodes in
lockstep"). So a task's answers are fixed by its cohort: the same tasks in the same cohorts give the same
bytes on any machine and worker count, and a cohort's answers do not depend on what other cohorts run
beside it. Outside `in_lockstep`, `product` computes at once.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import greenlet
import numpy as np

T = TypeVar("T")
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
class _Round:
    """The requests waiting for their products, by key in the order first asked."""

    waiting: dict[Hashable, list[tuple[int, Request]]] = field(default_factory=dict)

    def add(self, index: int, cohort: Hashable, request: Request) -> None:
        self.waiting.setdefault((cohort, request.key), []).append((index, request))


def _answers(requests: Sequence[tuple[int, Request]]) -> list[tuple[int, np.ndarray]]:
    """One product over every request's rows, split back into each request's own answer."""
    sizes = [len(request.rows) for _, request in requests]
    answer = requests[0][1].compute(np.concatenate([request.rows for _, request in requests]))
    bounds = np.cumsum([0, *sizes])
    return [(index, answer[bounds[at] : bounds[at + 1]]) for at, (index, _) in enumerate(requests)]


def in_lockstep(tasks: Sequence[Callable[[], T]], cohorts: Sequence[Hashable] | None = None) -> list[T]:
    """Each task's result, in order, the tasks run side by side with their `product`s batched among the tasks
    of the same cohort (`cohorts[i]`: task i's; default: one cohort). A task's exception is raised here, and the
    other tasks are dropped."""
    cohort_of = list(cohorts) if cohorts is not None else [0] * len(tasks)
    lanes = [_Lane(task) for task in tasks]
    results: list[Any] = [None] * len(tasks)
    round_ = _Round()

    def resume(index: int, *answer: np.ndarray) -> None:
        outcome = lanes[index].switch(*answer)  # a lane starts with no answer
        if lanes[index].dead:
            results[index] = outcome
        else:
            round_.add(index, cohort_of[index], outcome)

    for index in range(len(lanes)):
        resume(index)
    while round_.waiting:
        batches, round_ = list(round_.waiting.values()), _Round()
        for requests in batches:
            for index, answer in _answers(requests):
                resume(index, answer)
    return results
