"""Recover the bag of a run whose recorder died before finalizing it (SIGKILL, out of memory, power loss).

This is the ``ros2 bag reindex`` of the stack. rosbags writes an MCAP file as the magic, a header record,
then one chunk record (zstd) per ~1 MiB of messages followed by its message indexes, and only at close the
summary, the footer and ``metadata.yaml``. A recorder killed mid-run leaves the chunks it had flushed,
perhaps a partly written record at the end, and neither footer nor ``metadata.yaml``: rosbags refuses the
file ("File end magic is invalid"). :func:`recover_bag` keeps every complete record, closes the data
section with a footer whose summary offset is 0 (the MCAP specification's "no summary": a reader scans
the data section), reads that back with rosbags' own MCAP reader and writes a finalized bag of every
message recovered. The messages the recorder still held in memory (its open chunk, at most ~1 MiB: about
350 steps of the seven topics) never reached the disk and cannot be recovered.

:func:`recover_run_dir` does that for a run directory and then finishes it as the recorder would have:
``run.yaml`` (with the stop reason), ``metrics.json`` and ``figures/`` from the recovered bag. The damaged
bag is kept beside it as ``bag.unfinalized/``.
"""

from __future__ import annotations

import shutil
import struct
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uuv_sim.bag import TOPICS, BagError, BagWriter, load_bag

__all__ = ["MCAP_MAGIC", "Recovery", "complete_prefix", "needs_recovery", "recover_bag", "recover_run_dir"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER, _CHUNK, _DATA_END = 0x02, 0x06, 0x0F
#: Opcodes of the MCAP specification (0x01 header .. 0x10 data end); anything else is not a record start.
_OPCODES = frozenset(range(0x01, 0x11))
#: A footer with summary_start = summary_offset_start = 0 and summary_crc = 0: "no summary section".
_EMPTY_FOOTER = bytes([_FOOTER]) + struct.pack("<Q", 20) + bytes(20) + MCAP_MAGIC


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover_bag` found and kept. ``footer``: the file was complete up to its footer (the
    writer died after closing the MCAP file, before writing metadata.yaml)."""

    source: Path
    bytes_total: int
    bytes_kept: int
    chunks: int
    messages: dict[str, int]
    steps: int
    footer: bool

    def report(self) -> str:
        tail = ("the file was complete up to its footer" if self.footer else
                f"{self.bytes_total - self.bytes_kept:,} bytes of a record cut off at the end dropped")
        return (f"{self.source}: kept {self.chunks} complete chunks ({self.bytes_kept:,} of {self.bytes_total:,} "
                f"bytes; {tail}): {sum(self.messages.values()):,} messages, {self.steps} complete steps")


def complete_prefix(data: bytes) -> tuple[int, int, bool]:
    """(length of the leading complete records, number of chunk records in it, whether a footer was found).

    Walks the records (opcode u8, length u64 LE, body) from after the magic; stops at a record that runs
    past the end of ``data``, a byte that is not an opcode, or the footer."""
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f"not an MCAP file (no magic {MCAP_MAGIC!r} at the start)")
    pos, chunks = len(MCAP_MAGIC), 0
    while pos + 9 <= len(data):
        op = data[pos]
        if op not in _OPCODES:
            break
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        end = pos + 9 + length
        if end > len(data):
            break
        if op == _FOOTER:
            return pos, chunks, True
        chunks += op == _CHUNK
        pos = end
    return pos, chunks, False


def needs_recovery(bag: Path) -> bool:
    """True if ``bag`` (a rosbag2 directory) is what a writer that died leaves: an MCAP file and no
    metadata.yaml (rosbags writes metadata.yaml last, when it closes the bag)."""
    return bool(list(bag.glob("*.mcap"))) and not (bag / "metadata.yaml").exists()


def recover_bag(bag: str | Path, out: str | Path, *, custom_data: dict[str, str] | None = None) -> Recovery:
    """Write a finalized bag at ``out`` (must not exist) with every message of ``bag``'s complete chunks.

    ``out`` is removed again if anything fails (a :class:`BagError` naming the file is raised)."""
    from rosbags.rosbag2.storage_mcap import McapReader

    bag, out = Path(bag), Path(out)
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"{bag}: expected one .mcap file (what the recorder writes), found {len(files)}")
    data = files[0].read_bytes()
    end, chunks, footer = complete_prefix(data)
    if chunks == 0:
        raise BagError(f"{files[0]}: nothing to recover: no complete chunk (the recorder died before its first "
                       f"~1 MiB of messages reached the disk; {len(data):,} bytes)")
    with tempfile.TemporaryDirectory(prefix="uuv-recover-") as tmp:
        repaired = Path(tmp) / files[0].name
        repaired.write_bytes(data[:end] + bytes([_DATA_END]) + struct.pack("<QI", 4, 0) + _EMPTY_FOOTER)
        reader = McapReader(repaired)
        try:
            reader.open()
            conns = [c for c in reader.connections if c.topic in TOPICS]
            offered = {str(c.ext.offered_qos_profiles) for c in conns if getattr(c.ext, "offered_qos_profiles", None)}
            if len(offered) > 1:
                raise BagError(f"{files[0]}: the topics were recorded with different QoS ({sorted(offered)}); "
                               "expected the recorder's one QoS on every topic")
            qos = next((c.ext.offered_qos_profiles[0] for c in conns if getattr(c.ext, "offered_qos_profiles", None)),
                       None)
            custom = {"uuv_sim.source": "ROS 2 graph (uuv_recorder), recovered by uuv-bag recover",
                      **(custom_data or {}), "uuv_sim.recovered_from": str(files[0])}
            with BagWriter(out, custom_data=custom, **({"qos": qos} if qos is not None else {})) as writer:
                for conn, t_ns, raw in reader.messages(conns):
                    writer.write_raw(conn.topic, t_ns, raw)
                counts = dict(writer.counts)
        except Exception as err:  # rosbags' reader errors, decompression, a bad record, a full disk
            shutil.rmtree(out, ignore_errors=True)
            if isinstance(err, BagError):
                raise
            raise BagError(f"{files[0]}: cannot read the complete chunks back: {type(err).__name__}: {err}") from err
        finally:
            reader.close()
    return Recovery(source=files[0], bytes_total=len(data), bytes_kept=end, chunks=chunks, messages=counts,
                    steps=min(counts.values()) if counts else 0, footer=footer)


def recover_run_dir(run_dir: str | Path, *, figures: bool = True) -> Recovery:
    """Recover ``run_dir/bag`` in place (the damaged one kept as ``bag.unfinalized/``), then write
    run.yaml's stop reason, metrics.json and figures/ from it, as the recorder would have."""
    from uuv_sim.rundir import read_run_yaml, write_results, write_run_yaml

    run_dir = Path(run_dir)
    bag, kept, staging = run_dir / "bag", run_dir / "bag.unfinalized", run_dir / ".bag.recovering"
    if kept.exists():
        state = "" if bag.exists() else f", and {bag} is missing: an earlier recovery stopped half-way"
        raise BagError(f"{kept} exists already (an earlier recovery{state}): move it away first")
    if not needs_recovery(bag):
        raise BagError(f"{bag}: nothing to recover: not what a recorder that died leaves (an .mcap file without "
                       "metadata.yaml)")
    meta: dict[str, Any] = read_run_yaml(run_dir) or {}
    resolved = meta.get("resolved") or {}
    scenario = meta.get("scenario") if isinstance(meta.get("scenario"), dict) else {}
    custom = {k: str(v) for k, v in (("uuv_sim.scenario", scenario.get("name")), ("uuv_sim.seed", resolved.get("seed")),
                                     ("uuv_sim.dt_ns", resolved.get("dt_ns"))) if v is not None}
    shutil.rmtree(staging, ignore_errors=True)
    try:
        rec = recover_bag(bag, staging, custom_data=custom)
        bag.rename(kept)
        staging.rename(bag)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    n_steps = int(resolved.get("n_steps") or 0)
    completed = bool(rec.footer and n_steps and rec.steps >= n_steps)
    if completed:
        reason = ""
    else:
        reason = (f"the recorder died before finalizing the bag; uuv-bag recover kept {rec.steps} complete steps"
                  + (f" of {n_steps}" if n_steps else "") + f" ({rec.chunks} chunks of {rec.source.name})")
    run = meta.setdefault("run", {})
    run.update({"completed": completed, "stop_reason": reason, "steps_recorded": rec.steps, "recovered": {
        "from": str(kept), "bytes_kept": rec.bytes_kept, "bytes_total": rec.bytes_total, "chunks": rec.chunks,
        "footer": rec.footer, "messages": rec.messages, "steps": rec.steps}})
    write_run_yaml(run_dir, meta)
    record = load_bag(bag).record
    write_results(run_dir, record, figures=figures and len(record) > 0,
                  title=f"{scenario.get('name', 'run')} (ROS 2 graph, recovered)")
    return rec
