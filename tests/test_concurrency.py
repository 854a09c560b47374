"""The relief's parts side by side: the same relief as one after the other, errors that reach the caller, and a BLAS
limit that the process gets back."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from basrelief.core import concurrency
from basrelief.core.concurrency import beside, parts_own_the_cores, together
from conftest import ASTRONAUT


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def test_together_keeps_the_order_and_raises_what_a_part_raised():
    assert together(lambda: 1, lambda: 2, lambda: 3) == [1, 2, 3]

    def broken():
        raise ValueError("part two failed")

    with pytest.raises(ValueError, match="part two failed"):
        together(lambda: 1, broken)
    with pytest.raises(ValueError, match="part two failed"):
        beside(broken).result()


def test_the_blas_limit_is_the_last_relief_outs_to_restore():
    before = _blas_threads()
    with parts_own_the_cores():
        with parts_own_the_cores():  # a second relief while the first runs
            assert _blas_threads() == [1] * len(before)
        assert _blas_threads() == [1] * len(before)  # the first still holds it
    assert _blas_threads() == before
    go = threading.Event()

    def first():
        with parts_own_the_cores():
            go.wait(5)  # still inside when the second one leaves

    def second():
        with parts_own_the_cores():
            pass
        go.set()

    together(first, second)  # overlapping from two threads, leaving in the other order
    assert _blas_threads() == before


def test_the_relief_made_side_by_side_is_the_relief_made_in_turn(monkeypatch):
    from basrelief.config import PipelineConfig
    from basrelief.core.imageio import read_image
    from basrelief.relief.pipeline import make_relief


    image = read_image(ASTRONAUT, colour=True)
    cfg = PipelineConfig(size=(351, 421))
    parallel = make_relief(image, cfg)
    monkeypatch.setattr(concurrency, "cores", lambda: 1)
    serial = make_relief(image, cfg)
    np.testing.assert_array_equal(parallel.heights, serial.heights)
    np.testing.assert_array_equal(parallel.mask, serial.mask)
