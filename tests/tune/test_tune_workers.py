"""``mavobs tune smc --workers 2`` with its progress bar on (the default): PyGAD pickles the GA,
callbacks included, for its worker processes; it used to fail on the bar's stream (9
tracebacks, exit 1, no file). The parallel run must give the serial run's result."""


from mavobs import cli
from mavobs.controllers import load_controller_config


def test_two_workers_with_the_progress_bar_match_one_worker(tmp_path, capsys, monkeypatch):
    common = ["tune", "smc", "--generations", "2", "--population", "4", "--seed", "5",
              "--duration", "1", "--dt", "0.01"]
    par, ser = tmp_path / "par.toml", tmp_path / "ser.toml"
    assert cli.main([*common, "--workers", "2", "--out", str(par)]) == 0
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err and "wrote" in out, out + err
    assert cli.main([*common, "--out", str(ser), "--no-progress"]) == 0
    assert load_controller_config("smc", par).params.tolist() == \
        load_controller_config("smc", ser).params.tolist()
