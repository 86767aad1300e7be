"""Workers spawned deaf to Ctrl-C: a SIGINT in the first instants of a worker's life (while the new
Python still starts, before any of the worker's own code could ignore it) leaves it running, where
a plain spawned worker dies of it; the parent keeps its own Ctrl-C handler."""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import time
from collections.abc import Iterator

import pytest

from ease_agent.spawning import ctrl_c_deaf_spawn


def interrupted_at_start(context: multiprocessing.context.BaseContext) -> int | None:
    """The exit code of a spawned 1-s sleep sent SIGINT the moment it is started."""
    worker = context.Process(target=time.sleep, args=(1.0,))
    worker.start()
    os.kill(worker.pid, signal.SIGINT)
    worker.join(30)
    return worker.exitcode


@pytest.fixture
def answering_ctrl_c() -> Iterator[None]:
    """This process answers Ctrl-C, as `ease eval` does, set anew: what ran before in the test
    process (native libraries included) may have left SIGINT ignored at the OS level, and a plain
    worker would inherit that."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_a_worker_interrupted_while_it_starts_lives_on_where_a_plain_one_dies(answering_ctrl_c) -> None:  # type: ignore[no-untyped-def]
    assert interrupted_at_start(ctrl_c_deaf_spawn()) == 0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # this process still answers it
    assert interrupted_at_start(multiprocessing.get_context("spawn")) != 0


def test_a_pools_workers_finish_their_jobs_through_a_ctrl_c() -> None:
    with concurrent.futures.ProcessPoolExecutor(2, mp_context=ctrl_c_deaf_spawn()) as pool:
        futures = [pool.submit(time.sleep, 0.5) for _ in range(4)]
        for worker in multiprocessing.active_children():
            os.kill(worker.pid, signal.SIGINT)
        assert [future.result(timeout=60) for future in futures] == [None] * 4
