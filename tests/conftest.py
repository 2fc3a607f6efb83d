"""Fixtures for the whole suite."""

import pytest
from dynamixel_sdk import port_handler


@pytest.fixture(autouse=True)
def _restore_sdk_latency_timer():
    """The SDK's LATENCY_TIMER is a process-wide global that the driver sets from the config;
    restore it after every test so no test depends on which tests ran before it."""
    saved = port_handler.LATENCY_TIMER
    yield
    port_handler.LATENCY_TIMER = saved
