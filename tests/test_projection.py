"""Parameter projection (gcs_estimator/laws/projection.py)."""
import numpy as np
import pytest

from gcs_estimator.laws.projection import (
    ParameterBox,
    inertia_box_around,
    project_point,
    project_rate,
    project_step,
)

BOX = ParameterBox((0.01, 0.01, 0.02), (0.05, 0.05, 0.1))


def test_point_projection_clips_into_the_box_and_keeps_inside_points():
    """GIVEN points inside and outside the box THEN inside points are unchanged, outside ones clipped."""
    inside = np.array([0.02, 0.03, 0.05])
    np.testing.assert_array_equal(project_point(inside, BOX), inside)
    np.testing.assert_array_equal(project_point([-1.0, 0.03, 9.0], BOX), [0.01, 0.03, 0.1])
    assert BOX.contains(project_point([-1.0, 1.0, 0.0], BOX))


def test_rate_projection_drops_only_outward_components_on_the_boundary():
    """GIVEN p on the lower bound of axis 0 and the upper bound of axis 2
    THEN outward rates there are zeroed, inward rates and interior axes pass unchanged."""
    p = np.array([0.01, 0.03, 0.1])
    np.testing.assert_array_equal(project_rate(p, [-1.0, -1.0, 1.0], BOX), [0.0, -1.0, 0.0])
    np.testing.assert_array_equal(project_rate(p, [1.0, 1.0, -1.0], BOX), [1.0, 1.0, -1.0])


def test_projected_law_never_increases_distance_to_a_point_inside():
    """GIVEN random rates pointing toward a truth inside the box, from random starts
    WHEN stepped with project_step THEN the iterate stays in the box and ‖p − p*‖ never grows
    (the property that keeps the Lyapunov argument of eq. 11 under projection)."""
    rng = np.random.default_rng(0)
    truth = np.array([0.018, 0.02, 0.036])
    for _ in range(100):
        p = project_point(rng.uniform(0.0, 0.2, 3), BOX)
        for _ in range(50):
            d0 = np.linalg.norm(p - truth)
            p = project_step(p, (truth - p) * rng.uniform(0, 50, 3), 0.01, BOX)
            assert BOX.contains(p)
            assert np.linalg.norm(p - truth) <= d0 + 1e-15


@pytest.mark.parametrize("lower,upper", [((0.0,), (1.0,)), ((-1.0,), (1.0,)), ((2.0,), (1.0,)),
                                         ((1.0, 2.0), (3.0,)), ((float("nan"),), (1.0,))])
def test_bad_boxes_are_rejected(lower, upper):
    """GIVEN a non-positive inertia bound, lower ≥ upper, mismatched lengths or NaN THEN ValueError."""
    with pytest.raises(ValueError):
        ParameterBox(lower, upper)


def test_box_around_a_guess():
    """GIVEN a guess and factor 5 THEN the box is [guess/5, 5·guess]."""
    b = inertia_box_around([0.02, 0.02, 0.04], 5.0)
    np.testing.assert_allclose(b.lower, [0.004, 0.004, 0.008])
    np.testing.assert_allclose(b.upper, [0.1, 0.1, 0.2])
