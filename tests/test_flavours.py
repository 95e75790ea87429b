"""The ground side's autopilot flavours: one registry, looked up by heartbeat and by name."""

from __future__ import annotations

import pytest

from coopsearch_dialect import mavlink
from mission_ctrl.link import flavours as fl


@pytest.mark.parametrize("autopilot, vehicle_type, name", [
    (mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_QUADROTOR, "PX4"),
    (mavlink.MAV_AUTOPILOT_PX4, mavlink.MAV_TYPE_FIXED_WING, "PX4"),
    (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_QUADROTOR, "ArduCopter"),
    (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_TYPE_FIXED_WING, "ArduPlane"),
    (mavlink.MAV_AUTOPILOT_GENERIC, mavlink.MAV_TYPE_QUADROTOR, "ArduCopter"),
])
def test_a_vehicle_gets_the_flavour_its_heartbeat_names(autopilot, vehicle_type, name):
    assert fl.flavour_of(autopilot, vehicle_type).name == name


def test_users_name_flavours_as_the_registry_does_and_a_wrong_name_is_refused():
    assert fl.cli_names()[0] == "ardupilot"
    assert set(fl.cli_names()) == {f.cli_name for f in fl.flavours()}
    assert fl.flavour_named("px4") is fl.PX4_FLAVOUR
    with pytest.raises(fl.FlavourError, match="unknown autopilot 'inav'.*known: ardupilot"):
        fl.flavour_named("inav")


def test_px4_reads_the_takeoff_altitude_as_amsl_and_ardupilot_as_above_home():
    assert fl.PX4_FLAVOUR.takeoff_altitude(30.0, 488.0) == 518.0
    assert fl.ARDUCOPTER.takeoff_altitude(30.0, 488.0) == 30.0


def test_each_flavour_commands_the_modes_a_search_needs():
    for f in fl.flavours():
        for mode in ("GUIDED", "AUTO", "RTL", "LOITER"):  # ArduPlane has no LAND mode
            base, p2, p3 = f.set_mode_params(mode)
            assert base == float(fl.CUSTOM)
        with pytest.raises(fl.FlavourError):
            f.set_mode_params("NO_SUCH_MODE")


def test_a_flavour_name_is_registered_once():
    with pytest.raises(ValueError, match="registered twice"):
        fl.register(fl.ArduPilot("ArduCopter", "again", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                 True, False))
