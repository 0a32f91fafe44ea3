"""uuv_sim.recover (uuv-bag recover): a bag whose recorder died keeps every chunk that reached the disk."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from uuv_sim.bag import BagError, load_bag
from uuv_sim.cli import bag_main, sim_main
from uuv_sim.recover import complete_prefix, needs_recovery, recover_bag, recover_run_dir

REPO = Path(__file__).resolve().parents[2]
HELIX = REPO / "config" / "scenarios" / "paper_helix.yaml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An offline run of 20 s (2000 steps: several MCAP chunks of ~1 MiB)."""
    out = tmp_path_factory.mktemp("recover") / "run"
    assert sim_main(["run", str(HELIX), "--duration", "20", "--out", str(out), "--no-figures", "--quiet"]) == 0
    return out


def _messages(bag: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def _qos(bag: Path) -> dict[str, object]:
    with AnyReader([bag]) as reader:
        return {c.topic: c.ext.offered_qos_profiles for c in reader.connections}


def _kill(bag: Path, cut: float) -> tuple[Path, int]:
    """What a SIGKILLed recorder leaves: no metadata.yaml, the file cut at ``cut`` of its data section (inside a
    chunk: a partly written record). Returns the file and the number of chunks complete before the cut."""
    (bag / "metadata.yaml").unlink()
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    end, chunks, footer = complete_prefix(data)
    assert footer and chunks >= 3  # a finalized file: the walk stops at its footer
    kept = data[: int(end * cut)]
    mcap.write_bytes(kept)
    return mcap, complete_prefix(kept)[1]


def test_recover_bag_keeps_every_complete_chunk(run_dir: Path, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    shutil.copytree(run_dir / "bag", bag)
    original, qos = _messages(bag), _qos(bag)
    mcap, chunks = _kill(bag, 0.8)
    assert chunks >= 2 and needs_recovery(bag)
    with pytest.raises(BagError):
        load_bag(bag)  # as the recorder left it: unreadable
    rec = recover_bag(bag, tmp_path / "recovered")
    assert rec.chunks == chunks and rec.bytes_kept < rec.bytes_total == mcap.stat().st_size
    got = _messages(tmp_path / "recovered")
    assert 0 < len(got) < len(original)
    assert got == original[: len(got)]  # the same messages, bytes and log times, in the same order
    assert _qos(tmp_path / "recovered") == qos  # and the QoS the writer offered
    assert sum(rec.messages.values()) == len(got) and not rec.footer
    per_step: dict[int, set[str]] = {}
    for topic, t, _ in got:
        per_step.setdefault(t, set()).add(topic)
    assert rec.steps == sum(len(v) == 7 for v in per_step.values()) > 500  # the steps with all seven topics


def test_nothing_to_recover_before_the_first_chunk(run_dir: Path, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    shutil.copytree(run_dir / "bag", bag)
    _kill(bag, 0.0001)
    with pytest.raises(BagError, match="nothing to recover: no complete chunk"):
        recover_bag(bag, tmp_path / "recovered")
    assert not (tmp_path / "recovered").exists()


def test_not_an_mcap_file() -> None:
    with pytest.raises(BagError, match="not an MCAP file"):
        complete_prefix(b"PK\x03\x04 not a bag")


def test_recover_run_dir_finishes_the_run_directory(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    shutil.copytree(run_dir, out)
    before = load_bag(out / "bag").record
    _kill(out / "bag", 0.7)
    assert bag_main(["recover", str(out), "--no-figures"]) == 0
    assert (out / "bag.unfinalized").is_dir() and not needs_recovery(out / "bag")
    after = load_bag(out / "bag").record
    n = len(after)
    assert 0 < n < len(before)
    for name in ("t_ns", "eta", "eta_true", "nu_true", "ref", "eta_hat", "nu_hat", "f", "tau", "q_eta", "q_true",
                 "q_ref"):
        a, b = getattr(after, name), getattr(before, name)[:n]
        assert np.array_equal(a[:-1], b[:-1]), name
        last = ~np.isnan(a[-1]) if a.dtype.kind == "f" else np.ones(a[-1].shape, dtype=bool)
        assert np.array_equal(a[-1][last], b[-1][last]), name  # the last step may be cut inside: what it has
    meta = yaml.safe_load((out / "run.yaml").read_text())
    reason = meta["run"]["stop_reason"]
    assert meta["run"]["completed"] is False and "uuv-bag recover kept" in reason and "of 2000" in reason
    assert meta["run"]["recovered"]["from"] == str(out / "bag.unfinalized")
    assert json.loads((out / "metrics.json").read_text())["run"]["stop_reason"] == reason
    # a second recovery has nothing to do, and says so
    assert bag_main(["recover", str(out), "--no-figures"]) == 2


def test_writer_killed_after_the_footer_keeps_every_step(run_dir: Path, tmp_path: Path) -> None:
    """Died after closing the MCAP file but before metadata.yaml: every step is back, and the run completed."""
    out = tmp_path / "run"
    shutil.copytree(run_dir, out)
    (out / "bag" / "metadata.yaml").unlink()
    rec = recover_run_dir(out, figures=False)
    assert rec.footer and rec.steps == 2000 and rec.bytes_kept < rec.bytes_total  # the footer itself is rewritten
    meta = yaml.safe_load((out / "run.yaml").read_text())
    assert meta["run"]["completed"] is True and meta["run"]["stop_reason"] == ""
    assert _messages(out / "bag") == _messages(run_dir / "bag")
    info = yaml.safe_load((out / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = info["custom_data"]  # the scenario, seed and step from run.yaml are back in the bag
    assert custom["uuv_sim.seed"] == str(meta["resolved"]["seed"]) and custom["uuv_sim.dt_ns"] == "10000000"


def test_recover_run_dir_refuses_and_leaves_the_directory_as_it_was(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    shutil.copytree(run_dir, out)
    with pytest.raises(BagError, match="nothing to recover: not what a recorder that died leaves"):
        recover_run_dir(out, figures=False)  # a finalized bag
    _kill(out / "bag", 0.0001)  # no complete chunk
    before = sorted(p.name for p in out.iterdir())
    run_yaml = (out / "run.yaml").read_text()
    with pytest.raises(BagError, match="no complete chunk"):
        recover_run_dir(out, figures=False)
    assert sorted(p.name for p in out.iterdir()) == before and (out / "run.yaml").read_text() == run_yaml
    (out / "bag.unfinalized").mkdir()  # an earlier recovery's
    with pytest.raises(BagError, match=r"bag\.unfinalized exists already"):
        recover_run_dir(out, figures=False)
    assert not (out / ".bag.recovering").exists()
