"""Kernel factories are built once per specialisation, also when the CPU pool's threads ask at the same time."""

import threading
import time

import warp as wp

from kido_warp.kernels.factory import kernel_factory


def test_concurrent_first_calls_build_once_and_share_the_result():
    builds: list[int] = []

    @kernel_factory
    def make(width: int) -> wp.Function:
        builds.append(width)
        time.sleep(0.05)  # a slow build: without the lock every thread would start one

        @wp.func
        def scaled(x: float) -> float:
            return x * float(width)

        return scaled

    results: list[wp.Function] = []
    threads = [threading.Thread(target=lambda: results.append(make(3))) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert builds == [3]
    assert all(r is results[0] for r in results) and len(results) == 8
    assert make(4) is not results[0] and builds == [3, 4]


def test_a_factory_may_call_another():
    @kernel_factory
    def inner(n: int) -> int:
        return n + 1

    @kernel_factory
    def outer(n: int) -> int:
        return inner(n) * 2

    assert outer(1) == 4
