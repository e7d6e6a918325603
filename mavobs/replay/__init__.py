"""``mavobs replay``: run the observers over recorded tlogs (issue 5).

reader   tlog records through pymavlink, damage counted (damage.py)
collect  per-vehicle measurements through mavobs.mavlink.measurement (the companion's path)
run      several observers side by side on the same measurements
score    RMS, MSE, FPM, SPM vs the autopilot's estimate, BQR across observers
output   CSV and PNG
golden   the golden CSV regression (``python -m mavobs.replay.golden --regenerate``)
"""
