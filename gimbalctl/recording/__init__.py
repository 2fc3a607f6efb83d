"""Recording: what the control loops publish, written to one MCAP file per run (Foxglove opens
it as it is), read back and summarised.

- :class:`Recorder` (:mod:`.recorder`): a telemetry observer that queues samples on the loop's
  thread and writes them from its own thread; ``Gimbal.record(path)`` subscribes one.
- :mod:`.writer`: the MCAP file and its channels, through ``foxglove-sdk``.
- :mod:`.topics`: the topics, Foxglove schema names and gimbalctl's JSON schemas.
- :func:`scan_recording` (:mod:`.reader`): one streaming pass in bounded memory, every field
  checked (:mod:`.fields`), a cut or damaged file read up to the damage (:mod:`.mcapstream`);
  :func:`read_recording`: that pass into arrays; :class:`Summariser` and
  :func:`summarise_recording` (:mod:`.summary`).

Imports the telemetry types, the planning wing's forward kinematics and geometry, the health
type and the errors; must not import the controller, ``Gimbal``, the CLI or the simulator.
"""

from gimbalctl.recording.reader import ReadInfo, Recording, read_recording, scan_recording
from gimbalctl.recording.recorder import Recorder
from gimbalctl.recording.summary import Summariser, camera_speed, summarise_recording
from gimbalctl.recording.writer import GimbalInfo

__all__ = [
    "GimbalInfo",
    "ReadInfo",
    "Recorder",
    "Recording",
    "Summariser",
    "camera_speed",
    "read_recording",
    "scan_recording",
    "summarise_recording",
]
