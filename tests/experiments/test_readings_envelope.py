"""The claims framework of issue 16: declared readings (loaded from a scenario file, applied to
the scenario), the envelope over a reading's grid (ranges where a row holds and fails), the
seed interval, the JSON row keys and the beyond-the-paper split."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest

from mavobs import config
from mavobs.experiments import claims, envelope, readings


@dataclass(frozen=True)
class Sc:
    eps: float = 0.1
    n: int = 3
    other: float = 1.0


JUST = "closed form: the bias is a1 eps d / a2 (paper 1, eq. (12)), so eps sets it"


def _write(tmp_path, text):
    p = tmp_path / "exp.toml"
    p.write_text(text)
    return p


def test_reading_value_set_on_scenario_and_grid(tmp_path):
    p = _write(tmp_path, f"""other = 2.0
[readings.eps]
value = 0.04
range = [0.01, 0.16]
points = 5
scale = "log"
justification = "{JUST}"
[readings.n]
value = 4
range = [1, 8]
points = 4
justification = "{JUST}"
""")
    sc, rd = readings.load(Sc, "exp", p)
    assert sc.eps == 0.04 and sc.n == 4 and sc.other == 2.0
    g = rd["eps"].grid()
    assert g[0] == pytest.approx(0.01) and g[-1] == pytest.approx(0.16) and 0.04 in g
    assert g == sorted(g) and len(g) == 5        # 0.04 is a log-grid point already
    assert rd["n"].grid() == [1, 3, 4, 6, 8] and all(isinstance(v, int) for v in rd["n"].grid())
    sc2 = readings.apply(sc, rd, {"eps": 0.02})
    assert sc2.eps == 0.02 and sc2.n == 4
    assert readings.values(rd, sc2, ["eps"]) == {"eps": 0.02}


@pytest.mark.parametrize("body, msg", [
    ('[readings.zeta]\nvalue = 1\nrange = [0, 2]\njustification = "%s"' % JUST, "not a scenario key"),
    ('eps = 0.2\n[readings.eps]\nvalue = 0.1\nrange = [0, 1]\njustification = "%s"' % JUST, "state it once"),
    ('[readings.eps]\nvalue = 3\nrange = [0, 1]\njustification = "%s"' % JUST, r"value in \[lo, hi\]"),
    ('[readings.eps]\nvalue = 0.1\nrange = [0, 1]\njustification = "because"', "say why"),
    ('[readings.eps]\nvalue = 0.1\nrange = [0, 1]', "missing key 'justification'"),
    ('[readings.eps]\nvalue = 0.1\nrange = [0, 1]\nscale = "log"\njustification = "%s"' % JUST, "log"),
])
def test_bad_reading_is_one_config_error(tmp_path, body, msg):
    with pytest.raises(config.ConfigError, match=msg):
        readings.load(Sc, "exp", _write(tmp_path, body))


def test_apply_unknown_reading():
    rd = {"eps": readings.Reading("eps", 0.1, 0.0, 1.0, JUST)}
    with pytest.raises(config.ConfigError, match="unknown reading 'n'"):
        readings.apply(Sc(), rd, {"n": 2})


def test_describe_ranges_and_narrow():
    r = readings.Reading("alpha", 1.0, 0.8, 1.2, JUST)
    grid = [0.8, 0.9, 1.0, 1.05, 1.1, 1.2]
    text, rng = envelope.describe(r, grid, [False, False, False, True, False, False])
    assert rng["holds"] == [[1.05, 1.05]] and rng["fails"] == [[0.8, 1.0], [1.1, 1.2]]
    assert "holds for alpha in 1.05" in text and "narrow" in text
    text, _ = envelope.describe(r, grid, [True] * 6)
    assert text.startswith("holds over the whole alpha in [0.8, 1.2]")
    text, rng = envelope.describe(r, grid, [True, None, True, False, False, False])
    assert rng["missing"] == [0.9] and "1 grid points did not run" in text
    assert rng["holds"] == [[0.8, 0.8], [1.0, 1.0]]


class _FakeModule:
    """An experiment whose row 'a' holds for eps < 0.05 and row 'b' always."""

    @staticmethod
    def run(seed=0, quick=False, config=None, gains=None, overrides=None, seeds=None):
        eps = (overrides or {}).get("eps", 0.04)
        if eps > 0.15:
            raise ValueError("eps out of the observer's range")
        out = claims.Outcome("fake")
        out.add("a holds", "p", f"{eps}", eps < 0.05, key="a")
        out.add("b holds", "p", "x", True, key="b")
        return out


def test_compute_matches_rows_by_key(monkeypatch):
    import mavobs.experiments as ex

    monkeypatch.setattr(ex, "get", lambda name: _FakeModule)
    rd = {"eps": readings.Reading("eps", 0.04, 0.01, 0.2, JUST, values=(0.01, 0.02, 0.08, 0.2))}
    env, notes = envelope.compute("fake", rd)
    assert env["a"]["ranges"]["eps"]["holds"] == [[0.01, 0.04]]
    assert env["a"]["ranges"]["eps"]["fails"] == [[0.08, 0.08]]
    assert env["b"]["text"].startswith("holds for eps in [0.01, 0.08]") is False
    assert "0.2 did not run" in notes[0]
    assert env["b"]["ranges"]["eps"]["missing"] == [0.2]


class _SeedsModule:
    """An experiment whose row holds only when it is run over fewer than 5 seeds (a claim
    that one lucky seed passes and the interval over 30 does not)."""

    @staticmethod
    def run(seed=0, quick=False, config=None, gains=None, overrides=None, seeds=None):
        n = 30 if seeds is None else seeds
        out = claims.Outcome("fake")
        out.add("a holds", "p", f"{n} seeds", n < 5, key="a")
        return out


@pytest.mark.parametrize("seeds, holds", [(None, False), (30, False), (1, True)])
def test_envelope_runs_the_seeds_of_the_rows_it_describes(monkeypatch, seeds, holds):
    import mavobs.experiments as ex

    monkeypatch.setattr(ex, "get", lambda name: _SeedsModule)
    rd = {"eps": readings.Reading("eps", 0.04, 0.01, 0.2, JUST, values=(0.02, 0.04))}
    env, _ = envelope.compute("fake", rd, seeds=seeds)
    assert env["a"]["ranges"]["eps"]["holds" if holds else "fails"] == [[0.02, 0.04]]


def test_ci95_and_pmap_without_engine():
    lo, hi = envelope.ci95([1.0, 2.0, 3.0, 4.0])
    assert lo < 2.5 < hi
    assert envelope.ci95([1.0]) is None
    assert envelope.pmap(abs, [-1, -2]) == [1, 2]


def test_rows_json_keys_and_beyond_not_counted():
    out = claims.Outcome("x")
    out.add("c1", "< 2 s", "1.8 s", True, quote="converges in less than 2 s", where="Fig. 2",
            reading={"band": 0.05}, ci95=(1.7, 1.9), condition="seed 0, 10 s")
    out.add("c2", "p", "m", False, why="the paper's omission: no gains printed")
    out.beyond("continuous plant", "-", "m", False)
    assert out.summary() == "1/2 claims of the paper hold (1 rows beyond the paper, not counted)"
    rows = json.loads(claims.to_json(out.claims))
    need = {"experiment", "claim", "quote", "where", "paper", "measured", "holds", "reading",
            "envelope", "ci95", "condition"}
    assert all(need <= set(r) for r in rows)
    assert rows[0]["ci95"] == [1.7, 1.9] and rows[2]["beyond"] is True
    text = claims.format_table(out.paper_claims())
    assert '"converges in less than 2 s" (Fig. 2)' in text and "why: the paper's omission" in text
    assert out.add("c1", "p", "m", True).key == "c1-2"
    with pytest.raises(ValueError, match="two rows"):
        out.add("c3", "p", "m", True, key="c1")
