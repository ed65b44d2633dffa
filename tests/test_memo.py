"""Network answers kept by what fixes them (`ptm.models.memo`): once per key, within a capacity, the first kept."""

from __future__ import annotations

import numpy as np

from ptm.models.lockstep import in_lockstep, product
from ptm.models.memo import Memo, digest


def test_a_key_is_computed_once_and_its_answer_handed_out_again():
    memo: Memo[float] = Memo()
    calls: list[str] = []

    def compute(key: str) -> float:
        calls.append(key)
        return float(len(calls))

    answers = [memo.get(key, lambda key=key: compute(key)) for key in ("a", "b", "a", "a", "b", "c")]
    assert answers == [1.0, 2.0, 1.0, 1.0, 2.0, 3.0]
    assert calls == ["a", "b", "c"] and len(memo) == 3


def test_none_is_an_answer_like_any_other():
    memo: Memo[None] = Memo()
    calls = []
    for _ in range(3):
        memo.get("k", lambda: calls.append(1))
    assert calls == [1]


def test_a_full_memo_computes_each_new_key_every_time_and_keeps_what_it_held():
    row = np.zeros(100)  # 800 bytes, with the entry's 200: two fit in 2,000
    memo: Memo[np.ndarray] = Memo(capacity=2000)
    calls: list[int] = []

    def compute(key: int) -> np.ndarray:
        calls.append(key)
        return row + key

    for key in (1, 2, 3, 3, 1, 2):
        assert memo.get(key, lambda key=key: compute(key))[0] == key
    assert calls == [1, 2, 3, 3] and len(memo) == 2


def test_tasks_in_lockstep_that_compute_one_key_together_all_get_the_first_kept_answer():
    memo: Memo[float] = Memo()

    def task(number: int) -> float:  # each task's own computation pauses in lockstep and answers its number
        return memo.get("same", lambda: float(product("echo", lambda rows: rows, np.full((1, 1), number))[0, 0]))

    answers = in_lockstep([lambda number=number: task(number) for number in range(3)])
    assert answers == [0.0, 0.0, 0.0]  # all three computed; the first to resume kept its answer for the others
    assert memo.get("same", lambda: -1.0) == 0.0


def test_digests_tell_apart_values_shapes_and_types():
    a = np.arange(6, dtype=np.float16)
    assert digest(a) == digest(a.copy())
    assert len({digest(a), digest(a.reshape(2, 3)), digest(a.astype(np.float32)), digest(a + 1), digest(a, a)}) == 5
    assert digest(a[::2]) == digest(np.ascontiguousarray(a[::2]))  # a strided view digests as its values
