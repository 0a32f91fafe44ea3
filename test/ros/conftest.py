"""Fixtures of the ROS graph tests: each test module runs on its own ROS_DOMAIN_ID in a private Context."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import ros_helpers


@pytest.fixture(scope="module")
def ros_domain(request: pytest.FixtureRequest) -> int:
    """This module's ROS_DOMAIN_ID (the module sets ``DOMAIN_OFFSET``)."""
    return ros_helpers.domain_id(getattr(request.module, "DOMAIN_OFFSET", 0))


@pytest.fixture
def ros_context(ros_domain: int) -> Iterator[object]:
    """A private rclpy Context on the module's domain, shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240613)
