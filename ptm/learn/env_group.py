"""C's training environments, held in this process or split in order over worker processes.

Imitation's rounds and actor-critic's rollouts step every environment once per iteration, and a step (the
motion against pybullet, the embedding lookup, the local oracle C's windowed Dijkstra while it teaches) is
Python that one core runs while the other waits. An `EnvGroup` keeps each environment in one worker for the
whole training, so that its random streams and its teacher's plans stay with it, and runs a function on
every environment at once (`apply`); the results come back in environment order and are those of the
same calls made one by one in this process (tested). The workers are this machine's processes on either
backend: they live as long as the training and answer it many times a second, which tasks on a cluster
would not.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, cast

import numpy as np

from ptm.config import Params
from ptm.errors import PtmError
from ptm.learn.control_env import ControlHouse, LocalControlEnv, control_houses
from ptm.parallel import cpu_workers
from ptm.parallel.pool import lifeline, pool_context, tether
from ptm.parallel.workers import STEP_THREADS, start_worker


class EnvWorkerError(PtmError):
    """A worker's environment raised; the message carries its traceback."""


@dataclass(frozen=True)
class ControlEnvs:
    """Which environments a group holds: one per seed, on a split's houses (opened with their truths)."""

    params: Params
    data_dir: Path
    split: str
    with_hint: bool
    seeds: tuple[int, ...]

    def build(self, houses: list[ControlHouse], indices: Sequence[int]) -> list[LocalControlEnv]:
        """The environments at `indices`, on `houses`."""
        return [LocalControlEnv(self.params, houses, self.with_hint, seed=self.seeds[index]) for index in indices]


def restarted(env: LocalControlEnv, seed: int | None = None) -> np.ndarray:
    """A new task's first observation (`env.reset`, seeded where `seed` is given)."""
    return env.reset(seed=seed)[0]


def env_workers(params: Params) -> int:
    """Processes that step C's training environments (`parallel.env_workers`: 1 this one, 0 one per core)."""
    return params.parallel.env_workers or cpu_workers()


def _serve(connection: Connection, reader: Connection, envs: ControlEnvs, indices: range) -> None:
    """A worker: build its share of the environments, then run each (function, arguments) it is sent on them."""
    tether(reader)
    start_worker(None, STEP_THREADS, None)
    try:
        houses = control_houses(envs.params, envs.data_dir, envs.split, with_truths=True)[1]
        built = envs.build(houses, indices)
    except Exception:  # a house that cannot be opened: the training says which
        connection.send((False, traceback.format_exc()))
        return
    connection.send((True, (built[0].houses[0].table.bins, built[0].directions)))
    while (message := connection.recv()) is not None:
        function, arguments = message
        try:
            connection.send((True, [function(env, *call) for env, call in zip(built, arguments)]))
        except Exception:  # any error of an environment goes back to the training, with where it happened
            connection.send((False, traceback.format_exc()))
    for house in houses:
        house.scene.close()


class EnvGroup:
    """Environments to step together: a list in this process (`local`) or shares in workers (`started`)."""

    def __init__(self, envs: list[LocalControlEnv], connections: list[Connection], shares: list[range]) -> None:
        self._envs, self._connections, self._shares = envs, connections, shares
        self._stack = ExitStack()
        # what the environments' states index: their houses' heading bins and C's directions per panorama
        self.bins, self.directions = (envs[0].houses[0].table.bins, envs[0].directions) if envs else (0, 0)

    @classmethod
    def local(cls, envs: Sequence[LocalControlEnv] | EnvGroup) -> EnvGroup:
        """These environments, stepped in this process (a group stays as it is)."""
        return envs if isinstance(envs, EnvGroup) else cls(list(envs), [], [])

    @classmethod
    def started(cls, envs: ControlEnvs, houses: list[ControlHouse], workers: int) -> EnvGroup:
        """`envs` over `workers` processes, each opening the houses itself (in this process on `houses` for 1)."""
        count = len(envs.seeds)
        workers = min(workers, count)
        if workers <= 1:
            return cls(envs.build(houses, range(count)), [], [])
        shares = [range(count * index // workers, count * (index + 1) // workers) for index in range(workers)]
        group = cls([], [], shares)
        context = pool_context(["ptm.learn.env_group"])
        reader = group._stack.enter_context(lifeline(context))
        try:
            for share in shares:
                ours, theirs = context.Pipe()
                process = cast(Any, context).Process(  # a start method's context has Process
                    target=_serve, args=(theirs, reader, envs, share), daemon=True
                )
                process.start()
                theirs.close()
                group._connections.append(ours)
                group._stack.callback(process.join, 10)
            group.bins, group.directions = group._replies(group._connections)[0]  # each worker's are built
        except BaseException:
            group.close()
            raise
        return group

    def __len__(self) -> int:
        return len(self._envs) + sum(len(share) for share in self._shares)

    @staticmethod
    def _replies(connections: list[Connection]) -> list[Any]:
        """Every connection's reply, each read before any error is raised (so no answer is left for the next call)."""
        replies = []
        for connection in connections:
            try:
                replies.append(connection.recv())
            except EOFError:
                replies.append((False, "the worker ended without answering"))
        for succeeded, value in replies:
            if not succeeded:
                raise EnvWorkerError(f"a worker stepping C's training environments failed:\n{value}")
        return [value for _, value in replies]

    def apply(self, function: Callable[..., Any], calls: Sequence[tuple[Any, ...]] | None = None) -> list[Any]:
        """`function(env, *calls[i])` for every environment i (no arguments where `calls` is None), in order."""
        calls = list(calls) if calls is not None else [()] * len(self)
        if not self._connections:
            return [function(env, *call) for env, call in zip(self._envs, calls)]
        for connection, share in zip(self._connections, self._shares):
            connection.send((function, [calls[index] for index in share]))
        return [result for results in self._replies(self._connections) for result in results]

    def close(self) -> None:
        """Let the workers close their houses and end (a local group's environments are the caller's)."""
        for connection in self._connections:
            try:
                connection.send(None)
            except OSError:  # a worker that is gone already
                pass
        self._stack.close()
        for connection in self._connections:
            connection.close()
        self._connections = []

    def __enter__(self) -> EnvGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
