"""uuv_common.steptrace: the trace file round trip and the per-hop breakdown on a hand-made timeline."""

from __future__ import annotations

from pathlib import Path

import pytest

from uuv_common.steptrace import CRITICAL_PATH, StepTrace, breakdown, read_trace

POSE, INJ, EST, REF, WRENCH = "/uuv/measured_pose", "/uuv/observer/injection", "/uuv/estimate", "/uuv/reference", \
    "/uuv/wrench"


def _timeline(steps: int, us: int = 1000) -> list[tuple[str, str, str, int, int]]:
    """A lockstep timeline whose segments are known (us): pose hop 100, observer 200, controller's last
    input 150 after the injection (the reference comes after the estimate), controller 300, wrench hop 50,
    plant 200 (sum 1000 = the period)."""
    rows = []
    for k in range(steps):
        t = k * 1000
        rows += [("uuv_plant", "pub", POSE, k, t * us),
                 ("uuv_observer", "recv", POSE, k, (t + 100) * us),
                 ("uuv_observer", "pub", EST, k, (t + 290) * us),
                 ("uuv_observer", "pub", INJ, k, (t + 300) * us),
                 ("uuv_controller", "recv", POSE, k, (t + 120) * us),
                 ("uuv_controller", "recv", EST, k, (t + 320) * us),
                 ("uuv_controller", "recv", INJ, k, (t + 330) * us),
                 ("uuv_controller", "recv", REF, k, (t + 450) * us),
                 ("uuv_controller", "handled", REF, k, (t + 750) * us),
                 ("uuv_controller", "pub", WRENCH, k, (t + 750) * us),
                 ("uuv_plant", "recv", WRENCH, k, (t + 800) * us)]
    return rows


def test_breakdown_of_a_known_timeline() -> None:
    b = breakdown(_timeline(20), warmup=5)
    assert b["steps"] == 14  # k = 5 .. 18 (step 19 has no successor)
    means = [st["mean_us"] for st in b["critical_path"].values()]
    assert means == [100.0, 200.0, 150.0, 300.0, 50.0, 200.0]
    assert list(b["critical_path"]) == [label for label, _, _ in CRITICAL_PATH]
    assert b["step_period"]["median_us"] == 1000.0
    assert b["hops"][f"{WRENCH}: uuv_controller -> uuv_plant"]["median_us"] == 50.0
    assert b["callbacks"][f"uuv_controller on {REF}"]["median_us"] == 300.0


def test_incomplete_steps_are_left_out() -> None:
    rows = [r for r in _timeline(20) if not (r[0] == "uuv_observer" and r[3] == 10)]
    assert breakdown(rows, warmup=5)["steps"] == 13


def test_trace_file_round_trip(tmp_path: Path) -> None:
    tr = StepTrace("uuv_plant")
    tr.pub(POSE, 0)
    tr.recv(WRENCH, 0)
    tr.handled(WRENCH, 0)
    tr.end(1)
    path = tr.write(tmp_path / "t" / "trace_uuv_plant.csv")
    rows = read_trace(path)
    assert [(e, t, s) for _, e, t, s, _ in rows] == [
        ("pub", POSE, 0), ("cpu_start", "", 0), ("recv", WRENCH, 0), ("handled", WRENCH, 0), ("cpu_end", "", 1),
        ("peak_rss_kib", "", 1)]
    assert all(n == "uuv_plant" for n, *_ in rows)
    assert not list(tmp_path.glob("t/*.tmp"))
    b = breakdown(rows, warmup=0)
    assert b["steps"] == 0 and b["peak_rss_mib"]["uuv_plant"] > 1


def test_read_trace_rejects_another_file(tmp_path: Path) -> None:
    bad = tmp_path / "x.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match=r"x\.csv: header"):
        read_trace(bad)


def test_read_trace_names_the_line_of_a_bad_row(tmp_path: Path) -> None:
    bad = tmp_path / "trace_uuv_plant.csv"
    bad.write_text("node,event,topic,step,t_ns\nuuv_plant,pub,/uuv/wrench,0,12\nuuv_plant,pub,/uuv/wrench,x,13\n")
    with pytest.raises(ValueError, match=r"trace_uuv_plant\.csv:3: .*integer step and t_ns"):
        read_trace(bad)
