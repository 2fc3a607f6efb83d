"""Helpers of the CLI tests: run ``gimbalctl`` in-process on the simulator's virtual clock, and
check a JSON document against the published schema (``gimbalctl/cli/output.schema.json``)."""

import json
from pathlib import Path

import jsonschema
import pytest

import simulator
from gimbalctl.cli import main

ROOT = Path(__file__).resolve().parents[3]
SCHEMA = json.loads((ROOT / "gimbalctl" / "cli" / "output.schema.json").read_text())


class Runner:
    """``runner(*argv) -> (code, out, err)``; ``runner.json(*argv) -> (code, doc, err)`` also
    validates the document against the schema."""

    def __init__(self, capsys, clock=None):
        self.capsys = capsys
        self.clock = clock

    def __call__(self, *argv, clock=None):
        code = main(list(argv), clock=clock or self.clock or simulator.VirtualClock())
        out, err = self.capsys.readouterr()
        return code, out, err

    def json(self, *argv, clock=None):
        code, out, err = self(*argv, clock=clock)
        doc = json.loads(out)
        jsonschema.validate(doc, SCHEMA)
        return code, doc, err


@pytest.fixture
def cli(capsys):
    return Runner(capsys)


@pytest.fixture
def validate():
    return lambda doc: jsonschema.validate(doc, SCHEMA)
