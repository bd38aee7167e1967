"""Checks the OCP's cost tests share."""

import casadi as ca
import numpy as np
import pytest


def assert_cost_gradient_is_central_differences(problem, x, rng, directions: int, h: float = 1e-6) -> np.ndarray:
    """The gradient IPOPT gets (CasADi's AD of ``problem``'s cost at ``x``) equals central differences of
    the cost along ``directions`` random directions from ``rng``; returns the gradient."""
    grad = np.array(
        ca.Function("grad", [problem.w, problem.p], [ca.gradient(problem.cost, problem.w)])(x, problem.parameters)
    ).ravel()
    for _ in range(directions):
        d = rng.normal(size=problem.nw)
        fd = (problem.objective(x + h * d) - problem.objective(x - h * d)) / (2 * h)
        assert fd == pytest.approx(grad @ d, rel=1e-5, abs=1e-9)
    return grad
