"""The Dynamixel driver: servo IDs, models and ticks on one bus; nothing about joints or rotations.

Rooms, from the bottom up (each imports only rooms above it in this list):

- :mod:`.models` servo models: control-table items, units, tick conversions;
- :mod:`.packets` Protocol 2.0 / 1.0 packets of the hot path, built and parsed;
- :mod:`.ports` opening a serial device or a pyserial URL as an SDK port;
- :mod:`.servos` the servos expected (:class:`~.servos.ServoSpec`) and found;
- :mod:`.protocol` what differs between Protocol 1.0 and 2.0, chosen once per bus;
- :mod:`.link` one transaction on the port: the lock, the retry helper, SDK codes -> errors;
- :mod:`.streams` the goal Sync Write and the (Fast) Sync Read / per-servo reads;
- :mod:`.discovery`, :mod:`.watchdog`, :mod:`.health`, :mod:`.connect` Ping and scans, the Bus
  Watchdog, health reads, connect-time configuration;
- :mod:`.bus` the :class:`~.bus.DynamixelBus` façade that the controller and ``Gimbal`` use.

The driver never imports the simulator: a simulated port comes in as a port object.
"""
