"""The project's shape, checked: import contracts (lint-imports), the linter (ruff), module
size, jobs that run on a Python without Unix terminal modules, and an installed wheel that
runs the demo from an empty folder."""

from __future__ import annotations

import glob
import json
import os
import shutil
import subprocess
import sys
import sysconfig

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)
MAX_LINES = 400


def _tool(name: str) -> str:
    path = os.path.join(BIN, name)
    if not os.path.exists(path):
        path = shutil.which(name)
    if path is None:
        pytest.fail(f"{name} is not installed: it comes with the dev extra (./run test installs it)")
    return path


def test_import_contracts_hold():
    proc = subprocess.run([_tool("lint-imports")], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "0 broken" in proc.stdout


def test_linter_passes():
    proc = subprocess.run([_tool("ruff"), "check", "--no-cache", "."], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]


def test_no_module_over_400_lines():
    long = {}
    for path in glob.glob(os.path.join(ROOT, "hmi", "**", "*.py"), recursive=True) + \
            glob.glob(os.path.join(ROOT, "training", "**", "*.py"), recursive=True):
        with open(path, encoding="utf-8") as fh:
            n = sum(1 for _ in fh)
        if n > MAX_LINES:
            long[os.path.relpath(path, ROOT)] = n
    assert not long, f"split these into one concept each: {long}"


_BLOCKED = """\
import sys
for name in ("termios", "tty", "fcntl", "pty", "serial"):
    sys.modules[name] = None  # as on Windows (and no serial port opened)
from hmi.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_jobs_run_without_unix_terminal_modules(tmp_path):
    """What Windows lacks (termios, tty, fcntl, pty) made unimportable, and pyserial too (no
    serial port is opened): the jobs that need neither still work."""
    from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp
    from hmi.simulator.rig_files import write_rig

    write_rig("fixture", seed=3, sensor=1, out=str(tmp_path / "fx"), orientation=0,
              mounting="z-up", feedback=False)
    (tmp_path / "full.json").write_text(json.dumps(calibrate_simulated_wisp(3, 1).to_dict()))
    script = tmp_path / "blocked.py"
    script.write_text(_BLOCKED)
    env = {**os.environ, "WISP_HMI_HOME": str(tmp_path / "home")}

    def hmi(*args):
        proc = subprocess.run([sys.executable, str(script), *args], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, (args, proc.stderr[-2000:])
        return proc.stdout

    assert "data home:" in hmi("paths")
    for profile in glob.glob(os.path.join(ROOT, "profiles", "*.toml")):
        assert "is a valid profile" in hmi("profile", "validate", profile)
    assert "wrote the accelerometer calibration" in hmi("calibrate", "accel", "fx.csv", "--out", "cal.json")
    hmi("calibrate", "apply", "--cal", "full.json", "fx.csv", "--out", "fxc.csv")
    assert "wrote 5000 rows" in hmi("fuse", "fxc.csv", "--out", "fused.csv")
    header = (tmp_path / "fused.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,q_w,q_x,q_y,q_z")


def test_installed_wheel_runs_the_demo_from_an_empty_folder(tmp_path):
    """A wheel of the repo in a fresh virtual environment (its dependencies taken from this
    one's site-packages, so that nothing is downloaded; the editable install is not seen):
    the bundled model and profile come with it."""
    dist = tmp_path / "dist"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), ROOT],
                           capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr[-3000:]
    wheel = glob.glob(str(dist / "wisp_hmi-*.whl"))
    assert len(wheel) == 1
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    site = subprocess.run([str(venv / "bin" / "python"), "-c",
                           "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    # a plain path line: this venv's packages are importable, its .pth files (the editable
    # install's finder among them) are not run
    with open(os.path.join(site, "deps.pth"), "w") as fh:
        fh.write(sysconfig.get_paths()["purelib"] + "\n")
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"),
                              "install", "--no-deps", "-q", wheel[0]],
                             capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stderr[-3000:]
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "DISPLAY")}
    env["WISP_HMI_HOME"] = str(tmp_path / "home")
    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import hmi; print(hmi.__file__)"],
                           cwd=empty, env=env, capture_output=True, text=True, check=True).stdout
    assert where.startswith(site), where  # the wheel's copy, not the work tree
    demo = subprocess.run([str(venv / "bin" / "hmi"), "demo", "--seconds", "10", "--output", "dry-run"],
                          cwd=empty, env=env, capture_output=True, text=True, timeout=180)
    assert demo.returncode == 0, demo.stderr[-3000:]
    assert "nod -> click left" in demo.stdout
    assert os.listdir(empty) == []


def test_the_command_line_starts_without_the_heavy_libraries():
    """Every `hmi` command parses its arguments before SciPy, onnxruntime or PyTorch load (they
    load in the jobs that use them): the parser's names (body sites, gimbal mountings) live
    apart from the code that needs SciPy."""
    code = ("import sys\nfrom hmi.cli import build_parser\nbuild_parser()\n"
            "print(' '.join(m for m in ('scipy', 'onnxruntime', 'torch') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "", f"imported at start: {proc.stdout.strip()}"
