"""The exception tree: every error is a GimbalError and names where it happened."""

import pytest

import gimbalctl
from gimbalctl import errors


def test_every_public_error_derives_from_gimbal_error():
    classes = [getattr(errors, name) for name in errors.__all__]
    exceptions = [c for c in classes if issubclass(c, BaseException)]
    assert len(exceptions) >= 12
    for cls in exceptions:
        if issubclass(cls, Warning | KeyboardInterrupt):  # warnings; SIGTERM-as-Ctrl-C
            continue
        assert issubclass(cls, gimbalctl.GimbalError), cls


def test_input_errors_are_value_errors_so_numpy_style_callers_can_catch_them():
    for cls in (errors.InputError, errors.ConfigError, errors.PlanError, errors.LimitError):
        assert issubclass(cls, ValueError)


def test_config_error_names_file_and_key():
    err = errors.ConfigError(
        "expected a number, got 'fast'", path="g.toml", key="joint[2].max_speed_deg_s"
    )
    assert str(err) == "g.toml: joint[2].max_speed_deg_s: expected a number, got 'fast'"
    assert (err.path, err.key) == ("g.toml", "joint[2].max_speed_deg_s")


def test_limit_error_names_waypoint_and_joint():
    err = errors.LimitError("pitch 120.0 deg outside [-100, 100]", joint="pitch", waypoint=3)
    assert str(err).startswith("waypoint 3, joint 'pitch': ")
    assert err.joint == "pitch" and err.waypoint == 3


@pytest.mark.parametrize(
    "cls", [errors.BusTimeoutError, errors.CorruptReplyError, errors.ServoAlarmError]
)
def test_servo_scoped_errors_name_the_servo(cls):
    err = cls("no status packet", servo_id=7)
    assert str(err) == "servo ID 7: no status packet"
    assert err.servo_id == 7


def test_every_public_name_resolves():
    for name in gimbalctl.__all__:
        assert getattr(gimbalctl, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        gimbalctl.nope  # noqa: B018
