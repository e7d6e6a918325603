"""The one list of MAV_TYPEs that are not a vehicle: a HEARTBEAT from one of these is a ground
station, a companion or a payload, never the autopilot (the live link and replay both use it).

Plain integers (the MAV_TYPE enum of MAVLink's common.xml), so that replay need not import a
dialect to read it."""

from __future__ import annotations

#: MAV_TYPE values of components that are not a vehicle
NON_VEHICLE_TYPES = frozenset({
    5,     # MAV_TYPE_ANTENNA_TRACKER
    6,     # MAV_TYPE_GCS
    18,    # MAV_TYPE_ONBOARD_CONTROLLER
    26,    # MAV_TYPE_GIMBAL
    27,    # MAV_TYPE_ADSB
    30,    # MAV_TYPE_CAMERA
})
