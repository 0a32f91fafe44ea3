"""Trajectory-tracking controller, eqs. (32)-(44): a pure-numpy core and (in node.py) its rclpy wrapper."""

from uuv_controller.controller import (
    ControllerParams,
    ControlOutput,
    control,
    initial_state,
    shunting_filter,
    sig,
    step,
    tracking_errors,
    virtual_control,
)

__all__ = [
    "ControlOutput",
    "ControllerParams",
    "control",
    "initial_state",
    "shunting_filter",
    "sig",
    "step",
    "tracking_errors",
    "virtual_control",
]
