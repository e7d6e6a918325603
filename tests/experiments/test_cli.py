"""`mavobs experiment`: names, exit codes, --json rows, --plot figures."""

import json

from mavobs import cli
from mavobs.experiments.claims import Claim, format_table


def test_unknown_name_is_one_line_exit_2(capsys):
    assert cli.main(["experiment", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mavobs: unknown experiment 'nope'")
    assert "ireaco2013" in err[0] and "all" in err[0]


def test_json_rows_and_plots(tmp_path, capsys):
    rc = cli.main(["experiment", "ekbf_smc", "--quick", "--json", "--plot", str(tmp_path / "fig")])
    assert rc == 0
    rows = json.loads(capsys.readouterr().out)
    need = {"experiment", "claim", "quote", "where", "paper", "measured", "holds", "reading",
            "envelope", "ci95", "condition"}
    assert rows and all(need <= set(r) for r in rows)
    assert all(r["experiment"] == "ekbf_smc" and isinstance(r["holds"], bool) for r in rows)
    pngs = sorted((tmp_path / "fig").glob("*.png"))
    assert pngs and all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_table_output_and_config_errors(tmp_path, capsys):
    rc = cli.main(["experiment", "ekbf_smc", "--quick"])
    out = capsys.readouterr().out
    assert rc == 0 and "== ekbf_smc" in out and "claims of the paper hold" in out and "| holds" in out
    bad = tmp_path / "bad.toml"
    bad.write_text("duration_s = 1.0\nbogus = 3\n")
    assert cli.main(["experiment", "ekbf_smc", "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown key 'bogus'" in err[0]
    assert cli.main(["experiment", "all", "--config", str(bad)]) == 2


def test_format_table_wraps_and_marks():
    rows = [Claim("x", "a claim " * 12, "p", "m", False), Claim("x", "short", "p", "m", True)]
    text = format_table(rows)
    assert text.splitlines()[0].startswith("claim")
    assert "| NO" in text and "| yes" in text


def test_gains_file_replaces_the_controller_config(tmp_path, capsys):
    from mavobs.config import CONFIG_DIR

    same = tmp_path / "smc_same.toml"
    same.write_text((CONFIG_DIR / "controllers" / "smc.toml").read_text())
    assert cli.main(["experiment", "ekbf_smc", "--quick", "--json"]) == 0
    base = json.loads(capsys.readouterr().out)
    assert cli.main(["experiment", "ekbf_smc", "--quick", "--json", "--gains", str(same)]) == 0
    assert json.loads(capsys.readouterr().out) == base       # the shipped gains, same rows
    assert cli.main(["experiment", "ekbf_smc", "--gains", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli.main(["experiment", "smfo2023", "--gains", str(same)]) == 2
    assert "does not apply" in capsys.readouterr().err


def test_all_quick_runs_every_experiment(capsys):
    assert cli.main(["experiment", "all", "--quick", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["experiment"] for r in rows} == {"ireaco2013", "ekbf_smc", "iecon2006", "smfo2023"}
    # every part has landed: no row may be blocked
    assert not [r for r in rows if r["measured"].startswith("blocked:")]


def test_plot_naming_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "figs"
    f.write_text("not a directory")
    assert cli.main(["experiment", "ireaco2013", "--plot", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert "is a file; --plot names a directory" in err and len(err.splitlines()) == 1
    assert f.read_text() == "not a directory"
