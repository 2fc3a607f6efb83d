"""File formats gimbalctl reads: strict TOML tables, the gimbal config, waypoint files.

- :mod:`~gimbalctl.formats.tomlreader` typed, strict reading of one TOML table (errors name
  file, key and value; unknown keys refused);
- :mod:`~gimbalctl.formats.config` the gimbal configuration -> frozen, typed objects in radians;
- :mod:`~gimbalctl.formats.waypoints` orientations as users write them, and waypoint files.

Files in, validated values out; no bus traffic and no motion. Must not import the driver's bus,
the controller, ``Gimbal``, the CLI or the simulator.
"""
