"""`mavobs bench sim` runs and reports its figures (no speed asserted: that is the benchmark's job)."""

import json

from mavobs import cli


def test_bench_sim_reports_json(capsys):
    assert cli.main(["bench", "sim", "--sim-seconds", "8", "--repeat", "1", "--no-subprocess", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["in_process"]["sim_s"] == 8.0 and res["in_process"]["speed_x"] > 0
    assert res["in_process"]["inner_loop_hz"] == 400.0
    assert abs(res["in_process"]["final_alt_m"] - 5.0) < 0.5      # it flew (takeoff to 5 m)
    assert res["kernel_only"]["us_per_physics_step"] > 0
