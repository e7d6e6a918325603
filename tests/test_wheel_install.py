"""A built wheel, installed in a fresh venv, runs every command from a folder that is not the
source tree: the shipped configs and sample log are package data, found with importlib.resources.

The venv sees the test environment's third-party packages (numpy, numba, pymavlink...) through a
``.pth`` line naming that site-packages folder; a plain path line adds the folder to sys.path
without running its ``.pth`` files, so the editable install of this checkout (a meta-path finder
started from one) is not active in the venv, and ``import mavobs`` can only find the wheel's copy.
The wheel is built with ``--no-build-isolation`` (setuptools comes with the test extras), so the
test needs no network.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def _run(argv, cwd, timeout=600, env=None):
    r = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    return r


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory):
    """(venv bin dir, a scratch cwd outside the source tree, env) with the wheel installed."""
    base = tmp_path_factory.mktemp("wheel")
    build = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                  "-q", str(ROOT), "-w", str(base / "dist")], cwd=base, timeout=300)
    assert build.returncode == 0, build.stderr[-2000:]
    wheels = list((base / "dist").glob("mavobs-*.whl"))
    assert len(wheels) == 1
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    purelib = Path(subprocess.run([str(venv / "bin" / "python"), "-c",
                                   "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  capture_output=True, text=True, check=True).stdout.strip())
    (purelib / "test-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    inst = _run([sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install",
                 "--no-deps", "--no-index", "-q", str(wheels[0])], cwd=base, timeout=300)
    if inst.returncode != 0 and "no such option: --python" in inst.stderr:   # pip < 22.3
        inst = _run([str(venv / "bin" / "python"), "-m", "pip", "install", "--no-deps",
                     "--no-index", "-q", str(wheels[0])], cwd=base, timeout=300)
    assert inst.returncode == 0, inst.stderr[-2000:]
    work = base / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return venv / "bin", work, env


def test_the_wheel_ships_its_configs_and_not_the_source_tree(wheel_venv):
    bindir, work, env = wheel_venv
    r = _run([str(bindir / "python"), "-c", "import mavobs, mavobs.config as c; "
              "print(mavobs.__file__); print(c.CONFIG_DIR)"], cwd=work, env=env)
    assert r.returncode == 0, r.stderr
    mod, cfg = r.stdout.split()
    assert str(bindir.parent) in mod and str(ROOT) not in mod      # the wheel's copy, not the checkout
    r = _run([str(bindir / "mavobs"), "configs", "--json"], cwd=work, env=env)
    assert r.returncode == 0, r.stderr
    assert "ekbf_smc" in r.stdout and "hgo_flight" not in r.stdout and "smc_flight" in r.stdout
    r = _run([str(bindir / "mavobs"), "configs", "copy", "vehicles/ekbf_smc", "quad.toml"], cwd=work, env=env)
    assert r.returncode == 0 and (work / "quad.toml").read_text().strip()


def test_the_wheel_ships_both_personalities(wheel_venv):
    bindir, work, env = wheel_venv
    for autopilot in ("arducopter", "px4"):
        r = _run([str(bindir / "sim-vehicle"), "--autopilot", autopilot, "--help"], cwd=work,
                 env=env, timeout=120)
        assert r.returncode == 0 and "--autopilot" in r.stdout, r.stderr[-2000:]


def test_the_wheel_flies_the_demo_from_another_folder(wheel_venv):
    bindir, work, env = wheel_venv
    r = _run([str(bindir / "mavobs"), "demo", "--quiet", "--helix", "6", "--hold", "6"],
             cwd=work, env=env, timeout=900)
    assert r.returncode == 0, (r.stdout[-3000:], r.stderr[-3000:])
    assert "tracking RMS" in r.stdout and (work / "mavobs-demo" / "demo.png").stat().st_size > 0


@pytest.mark.parametrize("argv", [
    ["replay", "{sample}", "--observer", "hgo", "--out", "r.csv"],
    ["experiment", "ireaco2013", "--quick"],
    ["tune", "smc", "--generations", "2", "--population", "4", "--duration", "1", "--no-progress",
     "--out", "g.toml"],
    ["bench", "replay", "--repeat", "1", "--json"],
    ["run", "--vehicle", "quad_missing.toml", "--connect", "udpin:127.0.0.1:1"],
    ["replay", str(ROOT / "tests" / "data" / "px4-1.16-sih-offboard.ulg"), "--observer", "hgo",
     "--out", "u.csv"],
    ["sweep", "{sweep}", "--out", "s.csv", "--workers", "1", "--no-progress"],
    ["experiment", "smfo2023", "--quick", "--json"],
])
def test_the_wheel_runs_every_command_from_another_folder(wheel_venv, argv):
    bindir, work, env = wheel_venv
    sample = subprocess.run([str(bindir / "python"), "-c", "from mavobs.data import SAMPLE_TLOG; "
                             "print(SAMPLE_TLOG)"], capture_output=True, text=True, env=env,
                            cwd=work, check=True).stdout.strip()
    spec = work / "tiny_sweep.toml"
    spec.write_text('[sweep]\nkind = "simulate"\nduration_s = 1.0\nseeds = 1\n'
                    '[base]\nvehicle = "ekbf_smc"\nmission = "hold:0,0,1"\n'
                    '[grid]\nobserver = ["hgo", "smo"]\ncontroller = ["backstepping"]\n')
    argv = [a.replace("{sample}", sample).replace("{sweep}", str(spec)) for a in argv]
    r = _run([str(bindir / "mavobs"), *argv], cwd=work, env=env, timeout=900)
    out = r.stdout + r.stderr
    assert "Traceback" not in out, out[-3000:]
    if argv[0] == "run":      # a user file that is not there: one line naming it, exit 2
        assert r.returncode == 2 and "quad_missing.toml" in r.stderr, out[-2000:]
    else:
        assert r.returncode == 0, out[-3000:]
        assert "choose one of (none)" not in out
        assert "tests/data" not in out or argv[0] == "replay"
