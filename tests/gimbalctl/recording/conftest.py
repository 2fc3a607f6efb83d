"""Shared helpers: a simulated gimbal on a virtual clock, and decoding of Foxglove's protobuf
messages with the maintained decoder (mcap-protobuf-support), independent of our writer."""

from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import gimbalctl
import simulator

ROOT = Path(__file__).resolve().parents[3]
SIM = ROOT / "config" / "sim.toml"


def open_sim():
    return gimbalctl.open(SIM, clock=simulator.VirtualClock())


def decoded(path, topic):
    """(log_time ns, decoded protobuf message) of every message on ``topic``."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(m.log_time, d) for _, _, m, d in reader.iter_decoded_messages(topics=[topic])]


@pytest.fixture
def decode():
    """The :func:`decoded` helper, as a fixture (test modules cannot import conftest)."""
    return decoded


@pytest.fixture
def sim():
    with open_sim() as g:
        yield g
