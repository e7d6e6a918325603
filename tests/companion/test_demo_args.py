"""`mavobs demo` arguments that cannot give what they ask, refused before the emulator starts."""

from mavobs import cli


def test_a_hold_too_short_to_meet_the_gust_is_refused(capsys, tmp_path):
    rc = cli.main(["demo", "--hold", "1", "--out-dir", str(tmp_path / "d")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "--hold 1: the gust comes 2 s into the hold" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "d" / "sim.log").exists()      # nothing was started
