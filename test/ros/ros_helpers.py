"""Helpers of the ROS graph tests (imported by name; kept out of conftest.py so nothing collides with it)."""

from __future__ import annotations

import importlib.util
import os
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "config" / "scenarios" / "paper_helix.yaml"
#: Shunting-filter gains that let the surge filter reach the helix's 1.005 m/s (the printed A = 0.08,
#: B = 0.5, D = 0.3 bound it to 0.5 m/s); the offline runner and the graph get the same overrides.
WORKING_GAINS = {"controller.A": [1.0, 1.0, 1.0], "controller.B": [2.005, 1.0, 1.0], "controller.D": [1.0, 1.0, 1.0]}

for _pkg in ("uuv_common", "uuv_plant", "uuv_observer", "uuv_controller", "uuv_reference", "uuv_sim"):
    _spec = importlib.util.find_spec(_pkg)
    if _spec is None or _spec.origin is None:
        sys.modules.pop(_pkg, None)
        sys.path.insert(0, str(REPO / "src" / _pkg))

# Localhost-only discovery for everything this test process starts (read by rcl at rclpy.init).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)


def domain_id(offset: int) -> int:
    """A ROS_DOMAIN_ID for one test module: the run's (scripts/test.sh sets ROS_DOMAIN_ID) plus ``offset``.

    Kept in 1..200 (Fast DDS maps domain d to UDP ports 7400 + 250 d, valid up to d = 232).
    """
    base = int(os.environ.get("UUV_ROS_DOMAIN_ID") or os.environ.get("ROS_DOMAIN_ID") or (os.getpid() % 100 + 1))
    return (base + offset - 1) % 200 + 1


def spin_until(executor: Any, predicate: Any, timeout_s: float) -> bool:
    """Spin ``executor`` in short slices until ``predicate()`` or the wall-clock timeout."""
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def bag_counts(out: Path) -> dict[str, int]:
    """Messages per topic of ``out``/bag, read with rosbags (so the bag is finalized: metadata and index)."""
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "bag"]) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def as_received(record: Any) -> Any:
    """An offline record's estimate as a subscriber of /uuv/estimate sees it: ``eta_hat``'s angles through
    the message's quaternion (the offline record keeps the observer's raw angles). Changes ``record``."""
    from uuv_common.frames import through_quaternion

    record.eta_hat[:, 3:5] = [through_quaternion(th, ps) for th, ps in record.eta_hat[:, 3:5]]
    return record
