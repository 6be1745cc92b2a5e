"""The one angle wrap of minesim."""

from __future__ import annotations

import math

import numpy as np

from minesim.angles import wrap_angle


def test_angles_wrap_into_minus_pi_to_pi() -> None:
    assert wrap_angle(math.pi) == -math.pi
    assert wrap_angle(1.5 * math.pi) == -0.5 * math.pi
    assert wrap_angle(-2.5 * math.pi) == -0.5 * math.pi
    assert wrap_angle(0.25) == 0.25


def test_a_scalar_gives_a_float_and_an_array_an_array_of_its_shape() -> None:
    assert type(wrap_angle(7.0)) is float
    out = wrap_angle(np.full((2, 3), 7.0))
    assert isinstance(out, np.ndarray) and out.shape == (2, 3)


def test_the_wrap_is_python_floor_mod_bit_for_bit() -> None:
    values = np.random.default_rng(0).uniform(-50.0, 50.0, 1000)
    expected = [(v + math.pi) % (2.0 * math.pi) - math.pi for v in values.tolist()]
    assert [wrap_angle(v) for v in values.tolist()] == expected
    assert wrap_angle(values).tolist() == expected
