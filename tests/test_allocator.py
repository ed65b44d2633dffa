"""Every ptm process serves large blocks from glibc's heap and keeps what it frees (`ptm.allocator`)."""

import ctypes
import os
import subprocess
import sys

import numpy as np
import pytest

from ptm.allocator import _glibc
from ptm.parallel import pool_results
from tests.conftest import REPO

BLOCK = 64 * 2**20  # one large block: over glibc's largest mmap threshold (32 MB)

pytestmark = pytest.mark.skipif(_glibc() is None, reason="mallopt is glibc's; other C libraries are left alone")


class MallInfo2(ctypes.Structure):
    """glibc's `struct mallinfo2` (malloc.h): `hblkhd` is the bytes held in mmapped blocks."""

    _fields_ = [
        (name, ctypes.c_size_t)
        for name in (
            "arena",
            "ordblks",
            "smblks",
            "hblks",
            "hblkhd",
            "usmblks",
            "fsmblks",
            "uordblks",
            "fordblks",
            "keepcost",
        )
    ]


def mmapped_bytes_holding_a_block() -> int:
    """Bytes glibc holds in mmapped blocks while this process holds one freshly allocated `BLOCK`."""
    mallinfo2 = ctypes.CDLL(None).mallinfo2
    mallinfo2.restype = MallInfo2
    block = np.ones(BLOCK, np.uint8)
    held = int(mallinfo2().hblkhd)
    del block
    return held


def _fresh_process(code: str, **env: str) -> int:
    """What a new interpreter that runs `code` and then `mmapped_bytes_holding_a_block()` prints."""
    script = f"{code}\nfrom tests.test_allocator import mmapped_bytes_holding_a_block\nprint(mmapped_bytes_holding_a_block())"
    environment = {key: value for key, value in os.environ.items() if key != "PTM_MALLOC"} | env
    done = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=environment, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return int(done.stdout.split()[-1])


def test_a_process_left_alone_maps_the_block_which_the_verbs_serve_from_the_heap():
    assert _fresh_process("") >= BLOCK  # glibc's default: the measure sees a mapped block
    assert _fresh_process("from ptm.cli import main\nmain(['params', '--profile', 'micro'])") < BLOCK


def test_ptm_malloc_system_leaves_glibc_as_it_is():
    assert (
        _fresh_process("from ptm.cli import main\nmain(['params', '--profile', 'micro'])", PTM_MALLOC="system") >= BLOCK
    )


@pytest.mark.slow  # worker processes: not in the fast loop
def test_pool_workers_serve_the_block_from_the_heap():
    held = pool_results(mmapped_bytes_holding_a_block, [(), ()], 2, ["tests.test_allocator"], 1, lambda count: None)
    assert held == [held[0], held[0]] and held[0] < BLOCK
