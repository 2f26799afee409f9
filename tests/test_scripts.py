"""tests/scripts.py: a forked run answers as `subprocess.run([sys.executable, ...])` would."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest
from scripts import run_script, start_script

SCRIPT = """
import atexit, os, sys
atexit.register(lambda: print("atexit ran", flush=True))
print("argv", sys.argv[1:], "cwd", os.getcwd(), "flag", os.environ.get("FLAG"))
print("on stderr", file=sys.stderr)
if sys.argv[1] == "status":
    sys.exit(int(sys.argv[2]))
if sys.argv[1] == "message":
    sys.exit("a message")
if sys.argv[1] == "raise":
    raise KeyError("boom")
if sys.argv[1] == "import":
    import helper_on_pythonpath
    print(helper_on_pythonpath.VALUE, sys.path[0] == os.path.dirname(os.path.abspath(__file__)))
if sys.argv[1] == "sleep":
    import time
    time.sleep(60)
"""


@pytest.fixture
def script(tmp_path):
    path = tmp_path / "bin" / "script.py"
    path.parent.mkdir()
    path.write_text(textwrap.dedent(SCRIPT))
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "helper_on_pythonpath.py").write_text("VALUE = 'from PYTHONPATH'\n")
    return path


@pytest.mark.parametrize(
    ("args", "status", "on_stderr"),
    [
        (["status", "0"], 0, "on stderr"),
        (["status", "3"], 3, "on stderr"),
        (["message"], 1, "a message"),
        (["raise"], 1, "KeyError: 'boom'"),
    ],
)
def test_status_output_and_exit_handlers_as_a_fresh_interpreter_gives_them(script, tmp_path, args, status, on_stderr):
    env = {**os.environ, "FLAG": "set"}
    forked = run_script([script, *args], cwd=tmp_path, env=env)
    fresh = subprocess.run([sys.executable, script, *args], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert forked.returncode == fresh.returncode == status
    assert forked.stdout == fresh.stdout
    assert f"argv {args!r} cwd {tmp_path} flag set" in forked.stdout and "atexit ran" in forked.stdout
    assert on_stderr in forked.stderr and on_stderr in fresh.stderr


def test_pythonpath_modules_and_timeouts(script, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "lib")}
    done = run_script([script, "import"], cwd=tmp_path, env=env)
    assert done.returncode == 0 and "from PYTHONPATH True" in done.stdout, done.stderr
    (tmp_path / "data.json").write_text('{"a": [1, 2]}')
    module = run_script(["-m", "json.tool", "--compact", "data.json"], cwd=tmp_path)  # python -m MODULE ARGS
    assert module.returncode == 0 and module.stdout == '{"a":[1,2]}\n', module.stderr
    missing = run_script(["-m", "json.tool", "missing.json"], cwd=tmp_path)
    assert missing.returncode == 2 and "missing.json" in missing.stderr  # argparse's status and message
    with pytest.raises(subprocess.TimeoutExpired):
        run_script([script, "sleep"], cwd=tmp_path, timeout=1)
    process = start_script([script, "sleep"], cwd=tmp_path, log=tmp_path / "log")
    process.kill()
    assert process.wait(timeout=30) == -9 and process.poll() == -9  # killed by SIGKILL, as Popen says it


def test_a_rank_in_the_environment_needs_a_fresh_interpreter(script, tmp_path):
    with pytest.raises(ValueError, match="SLURM_PROCID"):
        run_script([script, "status", "0"], cwd=tmp_path, env={**os.environ, "SLURM_PROCID": "1"})
