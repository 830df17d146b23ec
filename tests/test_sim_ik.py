"""The IK's arithmetic: its direct calls of numpy's solve gufuncs give numpy's numbers, and a
singular system raises as :func:`numpy.linalg.solve` does."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

pytest.importorskip("mujoco")


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_the_ik_solves_are_numpys_bit_for_bit(seed, matrix):
    """The IK calls numpy's solve gufuncs directly: the same numbers as :func:`numpy.linalg.solve`
    on damped systems like its own (J J^T + lambda^2 I, J 6 x 7), for a vector or a matrix."""
    from quarc.sim import ik

    rng = np.random.default_rng(seed)
    J = rng.normal(size=(6, 7))
    A = J @ J.T + np.eye(6) * rng.choice([ik.DAMPING ** 2, ik.DAMPING ** 2 * 0.04])
    b = J if matrix else rng.normal(size=6)
    got = (ik._solve_mat if matrix else ik._solve_vec)(A, b)
    assert got.tobytes() == np.linalg.solve(A, b).tobytes()


def test_the_ik_solve_of_a_singular_system_raises_as_numpys_does():
    from quarc.sim import ik

    A = np.zeros((6, 6))
    for solve, b in ((ik._solve_vec, np.ones(6)), (ik._solve_mat, np.ones((6, 7)))):
        with pytest.raises(np.linalg.LinAlgError):
            with np.errstate(invalid="ignore"):
                solve(A, b)
