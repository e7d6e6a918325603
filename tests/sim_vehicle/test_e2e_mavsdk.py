"""MAVSDK (the native ``mavsdk`` 4.x binding, no separate server) flies ``sim-vehicle
--autopilot px4`` through its own Action, Offboard, Telemetry and Param plugins, unchanged:
wait until healthy and armable, arm, take off, OFFBOARD position hold, attitude setpoint at the
hover thrust, offboard stop (Hold), land, wait disarmed.

:func:`fly` is a plain MAVSDK script that knows nothing of the emulator: the same function flies
a real PX4 SITL (``make px4_sitl sihsim_quadx``; then ``fly("udpin://0.0.0.0:14540")``, the
offboard/API link PX4 SITL sends to), which is how the flight of the shared fixture
px4-1.16-sih-offboard.ulg was made. The emulator runs as a subprocess on a free port, stopped by
the test; every wait is bounded."""

from __future__ import annotations

import asyncio
import math
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import Attitude, OffboardAsync, PositionNedYaw  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync  # noqa: E402

from sv_helpers import SimProc, free_udp_port  # noqa: E402

#: wall-clock bound of the whole flight (it takes about 30 s idle; the machine may be loaded)
FLIGHT_TIMEOUT_S = 240.0


async def _first(gen, pred, timeout_s: float, what: str):
    """The first item of an async generator meeting ``pred``, within ``timeout_s``."""
    async def scan():
        async for item in gen:
            if pred(item):
                return item
    try:
        return await asyncio.wait_for(scan(), timeout_s)
    except asyncio.TimeoutError:
        raise AssertionError(f"{what} not within {timeout_s} s") from None


async def fly(url: str, log=print) -> dict:
    """Fly the mission on the PX4 at ``url`` with MAVSDK; returns what was observed."""
    seen = {}
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as m:
        await m.add_any_connection(url)
        drone = await m.first_autopilot(timeout_s=60.0)
        assert drone is not None, "no autopilot within 60 s"
        action, offboard = ActionAsync(drone), OffboardAsync(drone)
        telemetry, param = TelemetryAsync(drone), ParamAsync(drone)
        h = await _first(telemetry.subscribe_health(),
                         lambda h: h.is_armable and h.is_global_position_ok and h.is_home_position_ok,
                         60.0, "healthy and armable")
        seen["health"] = h
        hover = await param.get_param_float("MPC_THR_HOVER")
        seen["hover"] = hover
        log(f"healthy; MPC_THR_HOVER {hover:.3f}")
        await action.arm()
        await action.takeoff()
        await _first(telemetry.subscribe_flight_mode(), lambda f: f == FlightMode.TAKEOFF, 15.0, "Takeoff mode")
        await _first(telemetry.subscribe_flight_mode(), lambda f: f == FlightMode.HOLD, 60.0, "Hold after takeoff")
        pv = await _first(telemetry.subscribe_position_velocity_ned(), lambda p: True, 5.0, "a position")
        seen["takeoff_down_m"] = pv.position.down_m
        log(f"took off to {-pv.position.down_m:.2f} m")

        target = PositionNedYaw(0.5, -0.5, pv.position.down_m - 1.0, 0.0)
        await offboard.set_position_ned(target)
        await offboard.start()
        await _first(telemetry.subscribe_flight_mode(), lambda f: f == FlightMode.OFFBOARD, 10.0, "Offboard mode")

        def settled(p):
            v = p.velocity
            return math.dist((p.position.north_m, p.position.east_m, p.position.down_m),
                             (target.north_m, target.east_m, target.down_m)) < 0.3 and \
                math.hypot(v.north_m_s, v.east_m_s, v.down_m_s) < 0.1
        await _first(telemetry.subscribe_position_velocity_ned(), settled, 30.0, "holding the position setpoint")
        seen["position_held"] = True

        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, hover))
        p0 = await _first(telemetry.subscribe_position_velocity_ned(), lambda p: True, 5.0, "a position")
        await asyncio.sleep(3.0)
        p1 = await _first(telemetry.subscribe_position_velocity_ned(), lambda p: True, 5.0, "a position")
        seen["attitude_dz_m"] = p1.position.down_m - p0.position.down_m
        log(f"attitude at hover thrust: {seen['attitude_dz_m']:+.2f} m in 3 s")

        await offboard.set_position_ned(target)
        await asyncio.sleep(2.0)
        await offboard.stop()
        await _first(telemetry.subscribe_flight_mode(), lambda f: f == FlightMode.HOLD, 10.0, "Hold after offboard stop")
        await action.land()
        await _first(telemetry.subscribe_armed(), lambda a: not a, 90.0, "disarmed after landing")
        seen["disarmed"] = True
        log("landed and disarmed")
    return seen


def test_mavsdk_flies_the_px4_personality_unchanged():
    port = free_udp_port()
    sim = SimProc(["--autopilot", "px4", "--offboard-port", str(port), "--offboard-local-port", "0",
                   "--gcs-port", "0"], ready=False)     # PX4's own start-up: MAVSDK waits for health
    try:
        sim.read_line_with("ready", 120)
        t0 = time.monotonic()
        seen = asyncio.run(asyncio.wait_for(fly(f"udpin://127.0.0.1:{port}"), FLIGHT_TIMEOUT_S))
        wall = time.monotonic() - t0
    finally:
        out, err = sim.stop()
    assert seen["disarmed"] and seen["position_held"], out
    assert abs(seen["attitude_dz_m"]) < 0.6, seen
    assert 0.1 < seen["hover"] < 0.8
    # Hold is declared within NAV_MC_ALT_RAD (0.8 m) of MIS_TAKEOFF_ALT (2.5 m), seen here up to
    # a HEARTBEAT later (a real PX4 SITL: 1.74 m)
    assert -2.6 <= seen["takeoff_down_m"] <= -1.6, seen
    assert "Traceback" not in err, err
    print(f"MAVSDK flight: {wall:.1f} s wall")
