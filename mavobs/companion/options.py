"""What a companion session is asked to do (:class:`SessionOptions`, units in the names) and
what it did (:class:`SessionResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mavobs.companion.loop import CompanionLoop


@dataclass
class SessionOptions:
    url: str
    observer: str = "hgo"
    controller: str = "backstepping"
    vehicle: str = "ekbf_smc"
    gains: str | None = None
    observer_config: str | None = None
    mask: str | None = None
    #: rotor layout of SERVO_OUTPUT_RAW: "auto" reads FRAME_CLASS/FRAME_TYPE, a frame name
    #: (model.params.FRAMES) sets it; None: "auto" in control mode, the vehicle file's in
    #: monitor mode (which sends nothing but HEARTBEAT and stream requests)
    frame: str | None = None
    mission: str = "hold"
    rate_hz: float = 50.0
    telemetry_hz: float | None = None     # default max(100, 2 * rate)
    control: bool = False
    baud: int = 115200
    log: str | None = None
    tlog: str | None = None
    duration_s: float | None = None
    takeoff_alt_m: float = 2.0
    nogps: bool = False
    inputs: str = "auto"
    publish: str = "none"                 # none | named | debug
    heartbeat_timeout_s: float = 10.0
    #: wall seconds to wait for the autopilot's readiness and its acceptance of the arm (a
    #: real ArduCopter needs 20-45 s after boot: EKF origin, home, GPS)
    arm_timeout_s: float = 120.0
    stale_s: float = 0.5
    #: ArduCopter's GUID_TIMEOUT (s) set while flying, restored on exit (None leaves the
    #: autopilot's): how long it holds our last setpoint, turning by its body rate, before it
    #: levels the vehicle when our setpoints stop (README's blackout row: why 1 s)
    guid_timeout_s: float | None = 1.0
    link_timeout_s: float = 10.0
    max_track_error_m: float = 1.0      # control lost beyond this for 2 s: land (0: off)
    quiet: bool = False
    gust_n: float = 6.0
    hover_refine: bool = True
    source_system: int = 1
    source_component: int = 191
    #: gusts the autopilot applies on its own clock, (start_s, duration_s) in autopilot time
    #: (sim_vehicle --gust): 'gust' phases are aligned to the first window they can reach
    gust_windows: tuple = ()
    gust_lead_s: float = 2.0
    #: MOT_THST_EXPO for SERVO_OUTPUT_RAW inputs (None: read it in control mode; in monitor mode,
    #: which reads no parameter, ArduCopter's default 0.65)
    thrust_expo: float | None = None
    #: MAVLink 2 signing key file (32 raw bytes or a passphrase, as MAVProxy); None: unsigned
    signing_key: str | None = None
    #: with a key: refuse unsigned telemetry too (counted, in the summary)
    require_signed: bool = False
    #: send the controller's body-rate feed-forward (an autopilot keeps applying the last one
    #: until GUID_TIMEOUT when the link dies: the vehicle drifts)
    rate_ff: bool = True


@dataclass
class SessionResult:
    exit_code: int = 0
    loop: CompanionLoop | None = None
    events: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    control_t0_s: float | None = None
    phases: list = field(default_factory=list)   # (name, t_start_s autopilot time)
    hover_start: float | None = None
    hover_final: float | None = None
