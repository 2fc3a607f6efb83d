"""A truncated, corrupted or foreign file gives one clear InputError naming the file, what is
wrong and what could be read; never a traceback from deep inside a library."""

import numpy as np
import pytest

import gimbalctl
from gimbalctl.recording import GimbalInfo, Recorder
from gimbalctl.telemetry import CycleSample


@pytest.fixture
def recording(sim, tmp_path):
    path = tmp_path / "good.mcap"
    with sim.record(path):
        sim.move_to(np.radians([30.0, 10.0, 0.0]))
        sim.move_to(np.radians([-30.0, 0.0, 5.0]))
    return path


def test_the_good_file_reads(recording):
    assert len(gimbalctl.read_recording(recording).t) > 100


@pytest.mark.parametrize("keep", [0.2, 0.5, 0.9, 0.99])
def test_a_truncated_file_names_itself_and_what_could_be_read(recording, tmp_path, keep):
    data = recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(gimbalctl.InputError, match=r"cut\.mcap: (truncated|damaged)") as info:
        gimbalctl.read_recording(cut)
    assert "could be read" in str(info.value)


def test_a_flipped_byte_is_found_by_the_crc(recording, tmp_path):
    data = bytearray(recording.read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside the compressed chunk of messages
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(gimbalctl.InputError, match=r"flipped\.mcap: damaged MCAP file near byte"):
        gimbalctl.read_recording(bad)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "not an MCAP file"),
        (b"hello, this is text\n" * 10, "not an MCAP file"),
        (b"\x89MCAP0\r\n", "truncated|damaged"),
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
