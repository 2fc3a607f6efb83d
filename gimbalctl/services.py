"""The services a :class:`gimbalctl.gimbal.Gimbal` runs besides moves, as a mixin: recording
its telemetry to an MCAP file (:meth:`Services.record`, the work in
:mod:`gimbalctl.recording`) and serving it as a MAVLink gimbal device on live control
(:meth:`Services.serve_mavlink`, the work in :mod:`gimbalctl.mavlink`). Both wings are imported
only when used (foxglove-sdk and pymavlink are not needed to move a gimbal)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gimbalctl.clock import Clock
from gimbalctl.errors import GimbalError
from gimbalctl.formats.config import GimbalConfig
from gimbalctl.live import LiveControl
from gimbalctl.planning.geometry import GimbalGeometry
from gimbalctl.rotation.quaternion import Quaternion
from gimbalctl.telemetry import Telemetry

if TYPE_CHECKING:
    from gimbalctl.formats.mavlinkconfig import MavlinkConfig
    from gimbalctl.recording import Recorder

__all__ = ["Services"]


class Services:
    """Recording and the MAVLink device; the :class:`~gimbalctl.gimbal.Gimbal` provides the
    attributes."""

    config: GimbalConfig
    geometry: GimbalGeometry
    telemetry: Telemetry

    @property
    def clock(self) -> Clock:
        raise NotImplementedError  # provided by Gimbal

    @property
    def home_orientation(self) -> Quaternion:
        raise NotImplementedError  # provided by Gimbal

    def live(self, *, thread: bool = True) -> LiveControl:
        raise NotImplementedError  # provided by Gimbal

    @contextmanager
    def record(self, path: str | Path, *, live_view_port: int | None = None) -> Iterator[Recorder]:
        """Record every cycle, health read and event of this gimbal's moves (planned and live)
        into the MCAP file ``path`` while the block runs; opens in Foxglove as it is. Written
        from a thread of its own (see :mod:`gimbalctl.recording`); raises InputError before
        anything moves if the file cannot be created. ``live_view_port``: also serve it live
        to Foxglove on 127.0.0.1 at that port (0: any free one, see the recorder's
        ``live_view_port``)."""
        from gimbalctl.recording import GimbalInfo, Recorder  # foxglove-sdk only when recording

        control = self.config.control
        info = GimbalInfo(
            self.geometry, self.config.servo_ids, control.rate_hz, str(self.config.source)
        )
        recorder = Recorder(path, info, live_view_port=live_view_port)
        unsubscribe = self.telemetry.subscribe(recorder)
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
        self,
        url: str | None = None,
        *,
        settings: MavlinkConfig | None = None,
        ready: Callable[[Any], None] | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> Any:
        """Run as a MAVLink gimbal device (Gimbal Protocol v2, :mod:`gimbalctl.mavlink`) on
        ``url`` (pymavlink connection string; default ``udpin:127.0.0.1:14560``) with live
        control in a background thread, until ``should_stop()`` or Ctrl-C/SIGTERM; then brake,
        hold and release the link. ``settings``: the config's ``[mavlink]`` section by
        default; ``ready(device)`` is called once serving starts. Returns the device."""
        from gimbalctl.formats.mavlinkconfig import mavlink_config
        from gimbalctl.mavlink import DEFAULT_URL, run_device

        models = "/".join(dict.fromkeys(j.model for j in self.config.joints))
        return run_device(
            url or DEFAULT_URL,
            settings or mavlink_config(self.config),
            geometry=self.geometry,
            servo_ids=self.config.servo_ids,
            home=self.home_orientation,
            clock=self.clock,
            start_live=self.live,
            model=f"{models} gimbal",
            ready=ready,
            should_stop=should_stop or (lambda: False),
        )
