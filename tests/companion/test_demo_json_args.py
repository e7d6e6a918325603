"""`mavobs demo --autopilot ardupilot-json BINARY`: the user's mistakes about the firmware are one
line and exit 2 before anything starts (no binary, not one, not executable, not ArduCopter, not
SITL, no defaults file, a flag of the other autopilot); the defaults file is found in the
ArduPilot tree the binary lies in. No firmware needed: the binaries here are made by the test."""

import os
import shutil
import socket
import stat

import pytest

from mavobs import cli
from mavobs.companion import firmware


def _demo(tmp_path, *argv):
    return cli.main(["demo", "--out-dir", str(tmp_path / "d"), *argv])


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def _nothing_started(tmp_path):
    d = tmp_path / "d"
    assert not (d / "physics.log").exists() and not (d / "firmware.log").exists()
    assert not (d / "firmware").exists()


def _tree(tmp_path, content=b"#!/bin/sh\nexit 0\n", mode=0o755, parm=True):
    """An ArduPilot-like tree: ap/build/sitl/bin/arducopter (+ Tools/.../copter.parm)."""
    root = tmp_path / "ap"
    binary = root / "build" / "sitl" / "bin" / "arducopter"
    binary.parent.mkdir(parents=True)
    binary.write_bytes(content)
    binary.chmod(mode)
    if parm:
        p = root / firmware.DEFAULTS_REL
        p.parent.mkdir(parents=True)
        p.write_text("FRAME_CLASS 1\nFRAME_TYPE 0\n")
    return binary


def test_without_a_binary_it_says_how_to_get_one(capsys, tmp_path):
    rc = _demo(tmp_path, "--autopilot", "ardupilot-json")
    line = _one_line(capsys.readouterr().err)
    assert rc == 2
    assert "needs the ArduCopter SITL binary" in line
    assert "./waf configure --board sitl" in line and "./waf copter" in line and "git clone" in line
    _nothing_started(tmp_path)


@pytest.mark.parametrize("what", ["missing", "directory", "not-executable"])
def test_a_path_that_is_no_binary_is_named(capsys, tmp_path, what):
    if what == "missing":
        path = tmp_path / "nope" / "arducopter"
        want = "no such file"
    elif what == "directory":
        path = tmp_path
        want = "is a directory"
    else:
        path = _tree(tmp_path, mode=0o644)
        want = "not executable"
    rc = _demo(tmp_path, "--autopilot", "ardupilot-json", str(path))
    line = _one_line(capsys.readouterr().err)
    assert rc == 2
    assert str(path) in line and want in line and "./waf copter" in line
    _nothing_started(tmp_path)


def _elf(tmp_path, *strings):
    """A copy of a real ELF program (this Python) with strings appended: an ELF as the check reads it."""
    import sys
    exe = tmp_path / "prog"
    shutil.copyfile(os.path.realpath(sys.executable), exe)
    with open(exe, "ab") as f:
        for s in strings:
            f.write(b"\0" + s + b"\0")
    exe.chmod(0o755)
    return exe


@pytest.mark.parametrize("strings, want", [
    ((), "a program, not ArduCopter"),
    ((b"ArduPlane V4.7.0-dev", b"set simulation model"), "an ArduPilot ArduPlane build, not ArduCopter"),
    ((b"ArduCopter V4.7.0-dev",), "an ArduCopter build for a board, not SITL"),
])
def test_an_elf_that_is_not_arducopter_sitl_is_refused_before_it_runs(capsys, tmp_path, strings, want):
    exe = _elf(tmp_path, *strings)
    rc = _demo(tmp_path, "--autopilot", "ardupilot-json", str(exe), "--defaults", str(exe))
    line = _one_line(capsys.readouterr().err)
    assert rc == 2 and want in line and str(exe) in line
    _nothing_started(tmp_path)


def test_an_arducopter_sitl_elf_passes_the_check(tmp_path):
    exe = _elf(tmp_path, b"ArduCopter V4.7.0-dev", b"set simulation model")
    assert firmware.check_binary(str(exe)) == str(exe)


def test_the_defaults_are_found_in_the_binary_s_tree_and_through_a_link(tmp_path):
    binary = _tree(tmp_path)
    want = str(tmp_path / "ap" / firmware.DEFAULTS_REL)
    assert firmware.find_defaults(str(binary)) == want
    link = tmp_path / "bin" / "arducopter"
    link.parent.mkdir()
    link.symlink_to(binary)
    assert firmware.find_defaults(str(link)) == want
    other = tmp_path / "given.parm"
    other.write_text("SIM_RATE_HZ 1200\n")
    assert firmware.resolve_defaults(str(binary), str(other)) == str(other)


def test_no_defaults_file_is_one_line_naming_the_option(capsys, tmp_path):
    binary = _tree(tmp_path, parm=False)
    rc = _demo(tmp_path, "--autopilot", "ardupilot-json", str(binary))
    line = _one_line(capsys.readouterr().err)
    assert rc == 2 and "copter.parm" in line and "--defaults FILE" in line
    rc = _demo(tmp_path, "--autopilot", "ardupilot-json", str(binary), "--defaults", str(tmp_path / "no.parm"))
    line = _one_line(capsys.readouterr().err)
    assert rc == 2 and "--defaults" in line and "no.parm" in line
    _nothing_started(tmp_path)


@pytest.mark.parametrize("argv, want", [
    (["BINARY"], "for --autopilot ardupilot-json (the real firmware) only"),
    (["--speedup", "2"], "--speedup: for --autopilot ardupilot-json"),
    (["--instance", "3"], "--instance: for --autopilot ardupilot-json"),
    (["--frame", "x"], "--frame: for --autopilot ardupilot-json"),
    (["--autopilot", "ardupilot-json", "BINARY", "--realtime"], "--lockstep/--realtime is the emulator's"),
    (["--autopilot", "ardupilot-json", "BINARY", "--no-noise"], "--no-noise is the emulator's"),
    (["--autopilot", "ardupilot-json", "BINARY", "--speedup", "0"], "--speedup must be > 0"),
    (["--autopilot", "ardupilot-json", "BINARY", "--speedup", "50"], "--speedup must be > 0 and <= 3"),
    (["--autopilot", "ardupilot-json", "BINARY", "--instance", "-1"], "--instance must be 0..255"),
])
def test_a_flag_of_the_other_autopilot_or_out_of_range_is_one_line(capsys, tmp_path, argv, want):
    binary = str(_tree(tmp_path))
    rc = _demo(tmp_path, *[binary if a == "BINARY" else a for a in argv])
    line = _one_line(capsys.readouterr().err)
    assert rc == 2 and want in line, line
    _nothing_started(tmp_path)


def test_a_port_in_use_is_one_line_naming_the_instance(tmp_path):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for inst in range(200, 256):
        try:
            s.bind(("127.0.0.1", firmware.json_port(inst)))
            break
        except OSError:
            continue
    try:
        with pytest.raises(firmware.UserError) as ei:
            firmware.check_ports_free(inst)
        assert f"udp port {firmware.json_port(inst)} is in use" in str(ei.value)
        assert f"instance {inst}" in str(ei.value) and "--instance" in str(ei.value)
    finally:
        s.close()


def test_help_names_the_firmware_options(capsys):
    with pytest.raises(SystemExit):
        cli.main(["demo", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for word in ("--autopilot {emulator,ardupilot-json}", "ARDUCOPTER_BINARY", "--defaults FILE", "--speedup N",
                 "--instance I", "copter.parm"):
        assert word in out, word


def test_mode_bits_are_what_the_check_reads(tmp_path):
    binary = _tree(tmp_path, mode=0o755)
    assert firmware.check_binary(str(binary)) == str(binary)     # a script: judged when it runs
    binary.chmod(stat.S_IRUSR | stat.S_IWUSR)
    with pytest.raises(firmware.UserError):
        firmware.check_binary(str(binary))
