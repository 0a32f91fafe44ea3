"""The measured-pose channel (uuv_common.faults), the observer without measurement, the divergence guard, and
the offline runner with faults on: seeded, reproducible, counted, and nothing integrated that was rejected."""

from __future__ import annotations

import numpy as np
import pytest
from cores_helpers import SCENARIO

from uuv_common.config import load_scenario
from uuv_common.faults import FaultParams, MeasurementChannel, PoseMessage, receive
from uuv_common.model import body_to_ned
from uuv_controller.controller import DivergenceGuard
from uuv_observer import observer as obs
from uuv_sim.setup_run import build_setup, faults_of
from uuv_sim.simulate import simulate

ETA = np.array([1.0, 2.0, 3.0, 0.1, -0.2])


def run_channel(params: FaultParams, n: int) -> list[list[PoseMessage]]:
    ch = MeasurementChannel(params, n_steps=n)
    return [ch.emit(k, ETA + k) for k in range(n)]


def test_channel_is_seeded_and_reproducible() -> None:
    p = FaultParams(seed=3, pose_drop=0.2, pose_delay=0.1, delay_steps=2, pose_duplicate=0.1, noise_std=np.ones(5))
    a, b = run_channel(p, 200), run_channel(p, 200)
    assert [[(m.step, m.eta.tobytes()) for m in s] for s in a] == [[(m.step, m.eta.tobytes()) for m in s] for s in b]
    c = run_channel(FaultParams(seed=4, pose_drop=0.2, noise_std=np.ones(5)), 200)
    assert [m.eta.tobytes() for s in a for m in s] != [m.eta.tobytes() for s in c for m in s]


def test_drops_are_no_fix_messages_and_nested_across_rates() -> None:
    n = 5000
    dropped = {}
    for rate in (0.1, 0.3, 0.5):
        steps = run_channel(FaultParams(seed=1, pose_drop=rate), n)
        assert all(len(s) == 1 and s[0].step == k for k, s in enumerate(steps))  # one message per step, always
        dropped[rate] = {k for k, s in enumerate(steps) if s[0].no_fix}
        assert abs(len(dropped[rate]) / n - rate) < 0.03
        assert 0 not in dropped[rate] and n - 1 not in dropped[rate]  # first fix and last step never faulted
    assert dropped[0.1] <= dropped[0.3] <= dropped[0.5]


def test_noise_sequence_does_not_depend_on_the_drop_rate() -> None:
    std = np.array([0.1, 0.2, 0.3, 0.01, 0.02])
    clean = run_channel(FaultParams(seed=5, noise_std=std), 300)
    lossy = run_channel(FaultParams(seed=5, noise_std=std, pose_drop=0.5), 300)
    for a, b in zip(clean, lossy, strict=True):
        if not b[0].no_fix:
            assert a[0].eta.tobytes() == b[0].eta.tobytes()
    noise = np.array([s[0].eta - (ETA + k) for k, s in enumerate(clean)])
    np.testing.assert_allclose(noise.std(axis=0), std, rtol=0.2)
    assert clean[0][0].eta.tobytes() != (ETA + 0).tobytes()  # noise from step 0 on


def test_delayed_message_goes_out_late_with_its_old_stamp_before_the_step_message() -> None:
    steps = run_channel(FaultParams(seed=2, pose_delay=0.3, delay_steps=4), 400)
    delayed = [k for k, s in enumerate(steps) if s[-1].step == k and s[-1].no_fix]
    assert delayed
    for k in delayed:
        if k + 4 <= 398:
            late = [m for m in steps[k + 4] if m.step == k]
            assert len(late) == 1 and late[0].eta.tobytes() == (ETA + k).tobytes()
            assert steps[k + 4].index(late[0]) < len(steps[k + 4]) - 1  # before that step's own message
    assert all(m.step == 399 for m in steps[399])  # nothing late at the last step


def test_duplicate_is_the_same_stamped_message_twice() -> None:
    steps = run_channel(FaultParams(seed=2, pose_duplicate=0.3), 100)
    dups = [s for s in steps if len(s) == 2]
    assert dups
    for a, b in dups:
        assert a.step == b.step and a.eta.tobytes() == b.eta.tobytes()


def test_receive_takes_the_first_message_of_the_step_and_counts_the_rest() -> None:
    fix, nan = ETA, np.full(5, np.nan)
    got = receive(7, [PoseMessage(5, fix), PoseMessage(7, fix), PoseMessage(7, fix)])
    assert got.eta is fix and (got.out_of_step, got.no_fix) == (2, 0)
    got = receive(7, [PoseMessage(7, nan), PoseMessage(7, fix)])  # a no-fix is the step's message: no second try
    assert got.eta is None and (got.out_of_step, got.no_fix) == (1, 1)
    inf = ETA.copy()
    inf[3] = np.inf
    assert receive(1, [PoseMessage(1, inf)]).eta is None
    with pytest.raises(ValueError, match="no message stamped"):
        receive(3, [PoseMessage(2, fix)])


@pytest.mark.parametrize("bad", [{"pose_drop": 1.5}, {"pose_delay": -0.1}, {"delay_steps": 0},
                                 {"noise_std": np.array([1.0, 1.0, -1.0, 0.0, 0.0])},
                                 {"noise_std": np.array([np.nan, 0, 0, 0, 0])}])
def test_fault_params_are_validated(bad: dict) -> None:
    with pytest.raises(ValueError, match="FaultParams"):
        FaultParams(seed=0, **bad)


def test_observer_predicts_without_correction() -> None:
    """No measurement: eta_hat' = J(eta_hat) nu_hat, z and gamma2_hat held, f at eta_hat."""
    setup = build_setup(load_scenario(SCENARIO))
    rng = np.random.default_rng(0)
    x_o = np.concatenate([ETA, rng.normal(size=5), np.abs(rng.normal(size=5)), rng.normal(size=5)])
    tau = np.array([50.0, 1.0, -2.0])
    d = obs.predict_derivatives(0.0, x_o, tau, setup.observer)
    np.testing.assert_array_equal(d[:5], body_to_ned(ETA, x_o[5:10]))
    assert not d[10:].any()
    x1 = obs.predict(x_o, tau, 0.0, 0.01, setup.observer)
    np.testing.assert_array_equal(x1[10:], x_o[10:])
    _, _, f = obs.outputs(x_o, None)
    np.testing.assert_array_equal(f, obs.injection(x_o, ETA))
    # with a measurement the corrected step differs (the gamma1 sgn injection acts)
    assert not np.array_equal(obs.step(x_o, ETA + 1.0, tau, 0.0, 0.01, setup.observer)[:5], x1[:5])


def test_divergence_guard() -> None:
    g = DivergenceGuard(10.0, grace_s=5.0)
    ref = np.zeros(8)
    far = np.array([20.0, 0, 0, 0, 0])
    assert g.check(far, ref, 4.99) == ""
    assert g.check(np.array([6.0, 8.0, 0, 0, 0]), ref, 6.0) == ""  # exactly on the bound
    msg = g.check(far, ref, 6.0)
    assert msg.startswith("divergence: position error 20.000 m exceeds guards.max_position_error_m = 10 m")
    assert "t = 6.000 s" in msg
    assert g.check(np.full(5, np.nan), ref, 6.0)  # a non-finite pose is not "within bounds"
    with pytest.raises(ValueError, match="max_error"):
        DivergenceGuard(0.0)


# -- the offline runner with faults ----------------------------------------------------------------------


def _run(**overrides: object):  # type: ignore[no-untyped-def]
    sc = load_scenario(SCENARIO, overrides={"sim.duration": 20.0, **overrides})
    return simulate(build_setup(sc))


def test_no_fault_configured_builds_no_channel_and_zero_rates_are_the_same_run() -> None:
    sc = load_scenario(SCENARIO, overrides={"sim.duration": 2.0, "faults.pose_drop": 0.0, "faults.seed": 9})
    assert faults_of(sc) is None
    a, b = _run(**{"sim.duration": 2.0}), simulate(build_setup(sc))
    assert a.counters == b.counters == {}
    for name in ("eta", "eta_true", "eta_hat", "nu_hat", "f", "tau"):
        assert np.array_equal(getattr(a.record, name), getattr(b.record, name)), name


def test_offline_drops_are_recorded_as_no_fix_and_the_loop_still_tracks() -> None:
    r = _run(**{"faults.pose_drop": 0.5})
    assert r.completed
    rec = r.record
    no_fix = np.isnan(rec.eta[:, 0])
    assert no_fix.sum() == r.counters["pose_dropped"] == r.counters["rejected_no_fix"] > 800
    assert not np.isnan(rec.eta_true).any() and np.isfinite(rec.tau).all() and np.isfinite(rec.eta_hat).all()
    # the truth is unaffected where the pose came through, and the run is reproducible bit for bit
    np.testing.assert_array_equal(rec.eta[~no_fix], rec.eta_true[~no_fix])
    again = _run(**{"faults.pose_drop": 0.5})
    assert np.array_equal(again.record.tau, rec.tau)
    err = np.linalg.norm(rec.eta_true[-1, :3] - rec.ref[-1, :3])
    assert err < 0.5 * np.linalg.norm(rec.eta_true[0, :3] - rec.ref[0, :3])


def test_offline_noise_delay_and_duplicates_are_counted_never_integrated() -> None:
    r = _run(**{"faults.pose_noise_std": [0.1, 0.1, 0.1, 0.001, 0.001], "faults.pose_delay": 0.1,
                "faults.delay_steps": 5, "faults.pose_duplicate": 0.1, "faults.seed": 11})
    c = r.counters
    assert r.completed and c["pose_delayed"] > 100 and c["pose_duplicated"] > 100
    assert c["rejected_out_of_step"] == c["pose_duplicated"] + c["pose_late_sent"]
    assert c["rejected_no_fix"] == c["pose_delayed"]
    assert c["pose_messages"] == len(r.record) + c["pose_duplicated"] + c["pose_late_sent"]
    rec = r.record
    ok = ~np.isnan(rec.eta[:, 0])
    assert not np.array_equal(rec.eta[ok], rec.eta_true[ok])  # noisy measurement, clean ground truth


def test_offline_divergence_stops_before_the_wrench() -> None:
    r = _run(**{"guards.max_position_error_m": 5.0, "guards.grace_s": 1.0})
    assert not r.completed and r.stop_reason.startswith("divergence:")
    assert len(r.record) == 101 and np.isnan(r.record.tau[-1]).all() and np.isfinite(r.record.tau[:-1]).all()
    assert _run(**{"guards.max_position_error_m": None}).completed  # null disables it
