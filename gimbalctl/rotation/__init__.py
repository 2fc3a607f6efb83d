"""The rotation maths: quaternions, Euler angles, slerp, array kernels, input checks.

Pure, vectorised numpy; no clock, no I/O. Modules, bottom up: :mod:`.arrays` (array type
aliases), :mod:`.euler` (Euler kernels, the sequence list), :mod:`.kernels` (quaternion array
kernels, the hot paths), :mod:`.validate` (input checks), :mod:`.quaternion` (the
:class:`~.quaternion.Quaternion` type), :mod:`.slerp` (slerp on Quaternion values),
:mod:`.inputs` (the input boundary: orientations and rates as users give them, for the API, live
control, the CLI and the file formats).

Imports nothing of gimbalctl but :mod:`gimbalctl.errors`: not ``planning/``, the driver, the
file formats, the CLI, the controller, ``Gimbal`` or the simulator.
"""
