"""The run summary's odometer: path length from the world model's positions."""

import numpy as np
import pytest

from agent.runtime import Odometer


def _walk(odo: Odometer, xs_m: np.ndarray, teleport_at: int | None = None) -> None:
    for i, x in enumerate(xs_m):  # one position per 0.02 s cycle
        odo.update(0.02 * i, np.array([x, 0.0]), teleport_at == i)


def test_a_straight_run_reads_its_displacement_including_the_last_partial_sample():
    odo = Odometer()
    _walk(odo, np.linspace(-14.0, -1.3, 613))  # 12.24 s: 24 samples of 0.5 s and a partial one
    assert odo.distance_m == pytest.approx(12.7, abs=1e-9)


def test_a_teleport_keeps_the_path_before_it_and_restarts_after_it():
    odo = Odometer()
    xs = np.concatenate([np.linspace(0.0, 3.0, 101), np.linspace(-10.0, -8.0, 101)])  # beam back to -10 at index 101
    _walk(odo, xs, teleport_at=101)
    assert odo.distance_m == pytest.approx(5.0, abs=1e-9)
    odo.update(10.0, None, False)  # a cycle without a position changes nothing
    assert odo.distance_m == pytest.approx(5.0, abs=1e-9)
