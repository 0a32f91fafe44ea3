"""Sliding-mode velocity observer, eqs. (28)-(29): a pure-numpy core and (in node.py) its rclpy wrapper."""

from uuv_observer.observer import ObserverParams, derivatives, eta_error, initial_state, injection, outputs, step

__all__ = ["ObserverParams", "derivatives", "eta_error", "initial_state", "injection", "outputs", "step"]
