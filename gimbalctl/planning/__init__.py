"""Planning: from waypoints to a timed trajectory of joint angles (pure: no clock, no I/O).

Modules, bottom up: :mod:`.geometry` (the axis chain and joint limits), :mod:`.limits` (the
joint-limit checks and the camera speed cap), :mod:`.jacobian` (joint axes, the IK Jacobian),
:mod:`.kinematics` (FK and IK, gimbal lock), :mod:`.lookat` (a point -> an orientation),
:mod:`.timing` (time scalings), :mod:`.arcpath` (a great arc followed in joint space),
:mod:`.waypoint` and :mod:`.piece` (the planner's input and intermediate types),
:mod:`.smooth` (one spline through the waypoints), :mod:`.trajectory` (the sampled move) and
:mod:`.planner` (:func:`~.planner.plan`, the top).

Imports the rotation maths and :mod:`gimbalctl.errors` only: not the driver, the file formats,
the CLI, the controller, the servo map, ``Gimbal`` or the simulator.
"""
