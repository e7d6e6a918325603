"""`mavobs bench link --stages`: the in-process per-stage CPU breakdown runs the real chain and
reports every stage (no speed assertion: speed goals live in the benchmark, not in tests)."""

import json
import math

from mavobs.bench.link import STAGES
from mavobs.cli import main


def test_bench_link_stages_json_has_every_stage_of_a_controlled_frame(capsys):
    rc = main(["bench", "link", "--stages", "--seconds", "0.2", "--observers", "hgo,ekf", "--json"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    rows = json.loads(cap.out)
    assert [r["name"] for r in rows] == ["hgo", "ekf"]
    for r in rows:
        assert set(r) == {"name", "total_us"} | {f"{k}_us" for k in STAGES}
        assert all(math.isfinite(r[k]) and r[k] >= 0 for k in r if k != "name"), r
        # the controller, setpoint and packing ran (control started): a flown frame, not hover
        assert r["total_us"] > 0 and r["controller_us"] > 0 and r["mixing_us"] > 0 and r["pack_us"] > 0


def test_bench_link_stages_text_table(capsys):
    rc = main(["bench", "link", "--stages", "--seconds", "0.1", "--observers", "smo"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    header = next(ln for ln in cap.out.splitlines() if ln.startswith("observer"))
    assert header.split() == ["observer", "total", *STAGES]
    assert any(ln.split()[0] == "smo" for ln in cap.out.splitlines() if ln.strip())


def test_bench_link_stages_unknown_observer_is_one_clear_line(capsys):
    rc = main(["bench", "link", "--stages", "--observers", "nope"])
    cap = capsys.readouterr()
    assert rc != 0 and "unknown observer 'nope'" in cap.err and "Traceback" not in cap.err
