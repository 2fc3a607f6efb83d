"""The services a gimbal runs besides moves, as functions over its settings: recording its
telemetry to an MCAP file (:func:`record`, the work in :mod:`gimbalctl.recording`) and
serving it as a MAVLink gimbal device on live control (:func:`serve_mavlink`, the work in
:mod:`gimbalctl.mavlink`). Both wings are imported only when used (foxglove-sdk and pymavlink
are not needed to move a gimbal).

Owns :func:`record` and :func:`serve_mavlink`. Imports the settings, the clock, the error tree,
the control wing's live control, rotations and telemetry; the recording and MAVLink wings
lazily.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gimbalctl.clock import Clock
from gimbalctl.control import LiveControl
from gimbalctl.errors import GimbalError
from gimbalctl.rotation.quaternion import Quaternion
from gimbalctl.settings import Settings
from gimbalctl.telemetry import Telemetry

if TYPE_CHECKING:
    from gimbalctl.formats.mavlinkconfig import MavlinkConfig
    from gimbalctl.recording import Recorder

__all__ = ["record", "serve_mavlink"]


@contextmanager
def record(
    settings: Settings,
    telemetry: Telemetry,
    path: str | Path,
    *,
    live_view_port: int | None = None,
) -> Iterator[Recorder]:
    """Record every cycle, health read and event published on ``telemetry`` into the MCAP
    file ``path`` while the block runs (see ``Gimbal.record``)."""
    from gimbalctl.recording import GimbalInfo, Recorder  # foxglove-sdk only when recording

    config = settings.config
    info = GimbalInfo(
        settings.geometry, config.servo_ids, settings.loop.rate_hz, str(config.source)
    )
    recorder = Recorder(path, info, live_view_port=live_view_port)
    unsubscribe = telemetry.subscribe(recorder)
    try:
        yield recorder
    except BaseException as exc:  # a fault or Ctrl-C in the block: it stays the error
        unsubscribe()
        try:
            recorder.close()
        except GimbalError as failed:
            exc.add_note(str(failed))
        raise
    unsubscribe()
    recorder.close()


def serve_mavlink(
    settings: Settings,
    url: str | None,
    *,
    home: Quaternion,
    clock: Clock,
    start_live: Callable[[], LiveControl],
    mavlink: MavlinkConfig | None = None,
    ready: Callable[[Any], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> Any:
    """Serve the gimbal as a MAVLink gimbal device on ``url`` (see ``Gimbal.serve_mavlink``);
    returns the device."""
    from gimbalctl.formats.mavlinkconfig import mavlink_config
    from gimbalctl.mavlink import DEFAULT_URL, run_device

    config = settings.config
    models = "/".join(dict.fromkeys(j.model for j in config.joints))
    return run_device(
        url or DEFAULT_URL,
        mavlink or mavlink_config(config),
        geometry=settings.geometry,
        servo_ids=config.servo_ids,
        home=home,
        clock=clock,
        start_live=start_live,
        model=f"{models} gimbal",
        ready=ready,
        should_stop=should_stop or (lambda: False),
    )
