"""A cut or corrupted file gives every chunk before the damage (checked against the ``mcap``
library's own index of the whole file) and one line saying where reading stopped; a foreign,
empty or missing file one clear InputError naming the file; never a traceback from deep inside a
library. Also the recorder's queue and writer failures."""

from pathlib import Path

import numpy as np
import pytest

import gimbalctl
from gimbalctl.recording import GimbalInfo, Recorder
from gimbalctl.telemetry import CycleSample

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def recording(sim, tmp_path):
    path = tmp_path / "good.mcap"
    with sim.record(path):
        sim.move_to(np.radians([30.0, 10.0, 0.0]))
        sim.move_to(np.radians([-30.0, 0.0, 5.0]))
    return path


def test_the_good_file_reads(recording):
    assert len(gimbalctl.read_recording(recording).t) > 100


def chunked(sink_path, info, groups=12, per=100):
    """A recording written by the writer itself, its chunk closed after every ``per`` cycles
    (as the recorder's flush does every 0.5 s): (path, the samples written)."""
    from gimbalctl.recording.writer import McapSink

    sink = McapSink(sink_path, info)
    samples = []
    for g in range(groups):
        batch = [
            CycleSample(
                (g * per + i) * 0.01,
                np.radians([0.1 * (g * per + i), -0.05 * i, 0.0]),
                np.array([2048 + g * per + i, 2048 - i, 2048]),
                np.radians([0.1 * (g * per + i) - 0.05, -0.05 * i, 0.0]),
                "move",
            )
            for i in range(per)
        ]
        sink.write_cycles(batch)
        sink.flush()
        samples += batch
    sink.close({"cycles": len(samples), "healths": 0, "events": 0, "dropped": 0})
    return sink_path, samples


@pytest.fixture
def chunked_file(sim, tmp_path):
    return chunked(tmp_path / "chunked.mcap", GimbalInfo(sim.geometry, sim.config.servo_ids, 100.0))


@pytest.mark.parametrize("keep", [0.0, 0.2, 0.5, 0.77, 0.9, 0.99, 0.9999])
def test_a_cut_file_gives_every_chunk_before_the_cut_and_says_where(chunked_file, tmp_path, keep):
    from mcap.reader import make_reader

    path, samples = chunked_file
    data = path.read_bytes()
    with open(path, "rb") as f:  # the library's own index of the whole file: the truth
        summary = make_reader(f).get_summary()
    cut_at = max(int(len(data) * keep), 330)  # (the header and the metadata end at 326)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:cut_at])
    whole = [c for c in summary.chunk_indexes if c.chunk_start_offset + c.chunk_length <= cut_at]
    ends = max((c.message_end_time for c in whole), default=-1)
    start_ns = min(c.message_start_time for c in summary.chunk_indexes)
    expected = sum(1 for s in samples if start_ns + round(s.t * 1e9) <= ends)
    rec = gimbalctl.read_recording(cut)
    assert not rec.complete and len(rec.t) == expected
    np.testing.assert_array_equal(rec.t, [s.t for s in samples[:expected]])
    ticks = np.array([s.goal_ticks for s in samples[:expected]]).reshape(-1, 3)
    np.testing.assert_array_equal(rec.goal_ticks, ticks)
    line = rec.info.stop_text()
    offset = rec.info.stop.offset
    assert line.startswith(f"{cut}: read {expected} cycles up to byte {offset} of {cut_at}; ")
    assert f"the rest ({cut_at - offset} bytes) is cut" in line
    assert offset <= cut_at and (not whole or offset >= max(
        c.chunk_start_offset + c.chunk_length for c in whole))


def test_the_cli_reports_a_cut_file_with_one_warning_and_exit_0(chunked_file, tmp_path, capsys):
    from gimbalctl.cli import main

    path, samples = chunked_file
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert main(["report", str(cut)]) == 0
    out, err = capsys.readouterr()
    n = gimbalctl.read_recording(cut).t.size
    assert 0 < n < len(samples) and f"{n} cycles" in out
    assert err.startswith(f"warning: {cut}: read {n} cycles up to byte ") and err.count("\n") == 1
    assert main(["--json", "report", str(cut)]) == 0
    out, _ = capsys.readouterr()
    import json

    doc = json.loads(out)
    import jsonschema

    from gimbalctl.cli.output import SCHEMA_VERSION

    schema = json.loads((ROOT / "gimbalctl" / "cli" / "output.schema.json").read_text())
    jsonschema.validate(doc, schema)  # the envelope every command prints
    assert doc["ok"] and doc["command"] == "report" and doc["schema_version"] == SCHEMA_VERSION
    assert doc["warnings"] == [err.removeprefix("warning: ").strip()]
    assert doc["report"]["complete"] is False and doc["report"]["cycles"] == n


def test_a_flipped_byte_is_found_by_the_crc_and_what_precedes_it_is_read(chunked_file, tmp_path):
    from mcap.reader import make_reader

    path, _ = chunked_file
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    data = bytearray(path.read_bytes())
    victim = chunks[5]  # inside the sixth chunk's compressed records
    data[victim.chunk_start_offset + victim.chunk_length - 20] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    rec = gimbalctl.read_recording(bad)
    assert len(rec.t) == 500 and not rec.complete  # the five chunks before it
    before = chunks[4].chunk_start_offset + chunks[4].chunk_length
    assert before <= rec.info.stop.offset <= victim.chunk_start_offset
    line = rec.info.stop_text()
    assert f"{bad}: read 500 cycles up to byte {rec.info.stop.offset} of {len(data)}" in line
    assert "damaged there" in line and ("CRC" in line or "corrupt" in line)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "not an MCAP file"),
        (b"hello, this is text\n" * 10, "not an MCAP file"),
        (b"\x89MCAP0\r\n", "nothing to read: the file is cut at byte 8 of 8"),
    ],
)
def test_not_mcap_or_empty(tmp_path, content, message):
    path = tmp_path / "other.mcap"
    path.write_bytes(content)
    with pytest.raises(gimbalctl.InputError, match=rf"other\.mcap: ({message})"):
        gimbalctl.read_recording(path)


def test_a_missing_file(tmp_path):
    with pytest.raises(gimbalctl.InputError, match=r"absent\.mcap: cannot read"):
        gimbalctl.read_recording(tmp_path / "absent.mcap")


def test_an_mcap_file_of_someone_else_is_not_a_recording(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "foreign.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("x", "jsonschema", b"{}")
        channel = writer.register_channel("/other", "json", schema)
        writer.add_message(channel, 0, b"{}", 0)
        writer.finish()
    with pytest.raises(gimbalctl.InputError, match=r"foreign\.mcap: not a gimbalctl recording"):
        gimbalctl.read_recording(path)


def test_a_full_queue_drops_new_samples_instead_of_blocking(sim, tmp_path):
    info = GimbalInfo(sim.geometry, sim.config.servo_ids, 100.0)
    recorder = Recorder(tmp_path / "full.mcap", info, max_queued=5, flush_s=3600.0)
    for i in range(20):  # the writer sleeps for an hour: it drains at most once meanwhile
        recorder.on_cycle(CycleSample(i * 0.01, np.zeros(3), np.full(3, 2048), None, "move"))
    recorder.close()
    assert recorder.cycles + recorder.dropped == 20
    assert recorder.dropped >= 10
    rec = gimbalctl.read_recording(tmp_path / "full.mcap")
    assert len(rec.t) == recorder.cycles
    assert rec.metadata["recording"]["dropped"] == str(recorder.dropped)
    assert gimbalctl.summarise_recording(rec)["dropped"] == recorder.dropped


def test_a_failing_writer_never_stops_the_move_and_is_reported_at_the_end(
    sim, tmp_path, monkeypatch
):
    from gimbalctl.recording.writer import McapSink

    def disk_full(self, samples):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(McapSink, "write_cycles", disk_full)
    path = tmp_path / "full-disk.mcap"
    with pytest.raises(gimbalctl.GimbalError, match=r"full-disk\.mcap: writing failed.*space"):  # noqa: SIM117
        with sim.record(path):
            report = sim.move_to(np.radians([20.0, 0.0, 0.0]))
    assert not report.stopped and report.steps > 0  # the move ran to its end
    with pytest.raises(KeyboardInterrupt, match="Ctrl-C after the move") as info:  # noqa: SIM117
        with sim.record(path):
            sim.move_to(np.radians([0.0, 0.0, 0.0]))
            raise KeyboardInterrupt("Ctrl-C after the move")
    assert any("writing failed" in note for note in info.value.__notes__)


def test_a_recording_of_nothing_reads_as_zero_cycles_and_reports(sim, tmp_path, capsys):
    from gimbalctl.cli import main

    path = tmp_path / "nothing.mcap"
    with sim.record(path):
        pass
    rec = gimbalctl.read_recording(path)
    assert rec.t.shape == (0,) and rec.goal.shape == (0, 3) and rec.counts == {}
    summary = gimbalctl.summarise_recording(rec)
    assert summary["cycles"] == 0 and summary["tracking_error_deg"]["worst"]["yaw"] is None
    assert main(["report", str(path), "--plot", str(tmp_path / "nothing.png")]) == 0
    assert "0 cycles" in capsys.readouterr().out
