"""Runs of the checkout's command-line scripts (train.py, evaluate.py, `-m stochmotion...`) for the tests.

`run_script` answers as `subprocess.run([sys.executable, *argv], capture_output=True,
text=True)` does, and `start_script` as `subprocess.Popen`, but the process is forked from a
server that has already imported torch, Lightning and the package (multiprocessing's
"forkserver" with preloaded modules, one server per test process). Each run is still a
process of its own, with its own arguments, working directory, environment, output, signals
and exit status; it skips the interpreter's start and the import, about 5 s of the 6 s that a
tiny training run takes on one core. What differs from a fresh interpreter is that the
preloaded modules were imported with the server's environment and `sys.path`: a test of what
happens at start-up (an install, another checkout on `sys.path`, a variable read at import)
starts a real interpreter with `subprocess`, and the launchers that start ranks (torchrun,
Lightning's DDP launcher) start them as real interpreters themselves.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import runpy
import subprocess
import sys
import tempfile
import threading
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path

PRELOAD = ["torch", "lightning", "hydra", "stochmotion.training.run", "stochmotion.evaluation.protocol"]
# Read by Lightning when it is imported (`rank_zero_only.rank`), so a forked process would keep the server's.
RANK_VARIABLES = frozenset({"RANK", "LOCAL_RANK", "SLURM_PROCID", "JSM_NAMESPACE_RANK"})
_CONTEXT = multiprocessing.get_context("forkserver")
_CONTEXT.set_forkserver_preload(PRELOAD)


class ScriptProcess:
    """A started script, with the part of `subprocess.Popen`'s interface the tests use."""

    def __init__(self, argv: list[str], cwd: str, env: dict[str, str], log: Path | None):
        self.args = [sys.executable, *argv]
        self._folder = tempfile.TemporaryDirectory(prefix="script-")
        if log is None:  # captured, as capture_output=True
            self._out, self._err = Path(self._folder.name) / "stdout", Path(self._folder.name) / "stderr"
            self._out.touch()
            self._err.touch()
        else:  # both streams into `log`, as stdout=file, stderr=STDOUT
            log.touch()
            self._out = self._err = log
        self._process = _CONTEXT.Process(target=_main, args=(argv, cwd, env, str(self._out), str(self._err)))
        self._process.start()
        assert self._process.pid is not None, "a started process has a pid"
        self.pid: int = self._process.pid

    @property
    def returncode(self) -> int | None:
        """The exit status; -N for a process killed by signal N; None while it runs."""
        return self._process.exitcode

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        self._process.join(timeout)
        if self.returncode is None:
            raise subprocess.TimeoutExpired(self.args, timeout or 0)
        return self.returncode

    def kill(self) -> None:
        self._process.kill()

    def communicate(self, timeout: float | None = None) -> tuple[str, str]:
        """Wait (killing the process after `timeout` s, as subprocess.run does), then its stdout and stderr."""
        try:
            self.wait(timeout)
        except subprocess.TimeoutExpired as expired:
            self.kill()
            self.wait()
            output = self._out.read_text(), self._err.read_text()
            raise subprocess.TimeoutExpired(self.args, expired.timeout, *output) from None
        output = self._out.read_text(), self._err.read_text()
        self._folder.cleanup()
        return output


def start_script(
    argv: Sequence[str | os.PathLike],
    *,
    cwd: str | os.PathLike,
    env: Mapping[str, str] | None = None,
    log: Path | None = None,
) -> ScriptProcess:
    """`python ARGV...` started in a forked process: argv is a script's path and its arguments, or "-m", a module, ...

    log: a file for both output streams; by default they are captured (`communicate`).
    """
    environ = dict(os.environ if env is None else env)
    ranked = sorted(RANK_VARIABLES.intersection(environ))
    if ranked:
        raise ValueError(
            f"{ranked} give the process a rank, which Lightning reads when it is imported: "
            "start it with subprocess, as a fresh interpreter"
        )
    return ScriptProcess([str(a) for a in argv], str(cwd), environ, log)


def run_script(
    argv: Sequence[str | os.PathLike],
    *,
    cwd: str | os.PathLike,
    env: Mapping[str, str] | None = None,
    timeout: float | None = None,
) -> subprocess.CompletedProcess:
    """`python ARGV...` to completion in a forked process: its status and its stdout and stderr, as text.

    Raises subprocess.TimeoutExpired, the process killed, after `timeout` seconds.
    """
    process = start_script(argv, cwd=cwd, env=env)
    stdout, stderr = process.communicate(timeout)
    return subprocess.CompletedProcess(process.args, process.wait(), stdout, stderr)


def run_python(
    argv: Sequence[str | os.PathLike],
    *,
    cwd: str | os.PathLike,
    env: Mapping[str, str] | None = None,
    timeout: float | None = None,
) -> subprocess.CompletedProcess:
    """`python ARGV...` to completion: forked (`run_script`) unless its environment gives it a rank.

    A process with a rank (RANK_VARIABLES) is a fresh interpreter, since Lightning reads the
    rank when it is imported.
    """
    environ = dict(os.environ if env is None else env)
    if RANK_VARIABLES.isdisjoint(environ):
        return run_script(argv, cwd=cwd, env=environ, timeout=timeout)
    command = [sys.executable, *map(str, argv)]
    return subprocess.run(command, cwd=cwd, env=environ, capture_output=True, text=True, timeout=timeout)


def _main(argv: list[str], cwd: str, env: dict[str, str], out: str, err: str) -> None:
    """The forked process: what `python ARGV` does after its imports, then exit with its status."""
    for fd, path in ((1, out), (2, err)):
        stream = os.open(path, os.O_WRONLY | os.O_APPEND)
        os.dup2(stream, fd)
        os.close(stream)
    stdin = os.open(os.devnull, os.O_RDONLY)
    os.dup2(stdin, 0)
    os.close(stdin)
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    # sys.path as the interpreter starts it: the script's folder (or, with -m, the working
    # directory), then $PYTHONPATH, then what the server has
    module = argv[0] == "-m"
    first = cwd if module else os.path.dirname(os.path.abspath(argv[0]))
    sys.path[:0] = [first, *filter(None, env.get("PYTHONPATH", "").split(os.pathsep))]
    code = 0
    try:
        if module:
            sys.argv = [argv[1], *argv[2:]]
            runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
        else:
            sys.argv = list(argv)
            runpy.run_path(argv[0], run_name="__main__")
    except SystemExit as done:
        if done.code is None or isinstance(done.code, int):
            code = done.code or 0
        else:  # sys.exit("message"): the message on stderr, status 1
            print(done.code, file=sys.stderr)
            code = 1
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:  # what the interpreter does on its way out
        threading._shutdown()  # type: ignore[attr-defined]  # join the threads that are not daemons
        atexit._run_exitfuncs()
        for output in (sys.stdout, sys.stderr):
            if not output.closed:  # a script may close them (json.tool closes its output)
                output.flush()
    os._exit(code)
