"""``sim-vehicle --autopilot px4``: the papers' quadrotor (the same plant and kernel as the
ArduCopter personality) behind a PX4 1.16 personality: its HEARTBEAT and modes
(:mod:`.modes`), its commander (arming, user mode intention, takeoff, land detector, offboard
loss failsafe: :mod:`.commander`), its OFFBOARD setpoints (:mod:`.offboard`), the streams of its
"onboard" and "normal" MAVLink instances (:mod:`.streams`), its parameters with their PARAM
protocol encoding (:mod:`.params`), its start-up (:mod:`.estimator`) and its SITL ports
(:mod:`.cli`). Learned from PX4-Autopilot (src/modules/commander, src/modules/mavlink,
src/modules/navigator), MAVSDK and a real PX4 1.16 SITL (SIH) log, not from the companion.
"""
