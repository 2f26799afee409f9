"""Bad input (issue point 6): each gives one clear error and a non-zero exit.

A typo in a config option or key (Hydra's message, listing the valid choices); a
`resume=` or `run_dir=` that is not a run; a truncated or foreign checkpoint; and
every kind of malformed data, through `train` and through train.py. The command
lines run three at a time: most of their time is importing torch.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import format_rows, small_h36m_files, write_release
from faults import foreign_checkpoint, truncate
from harness import compose_train, in_process, run_all, tail, tiny_run, train_args, tree
from omegaconf import OmegaConf

from stochmotion import methods
from stochmotion.data.readers import DataFormatError
from stochmotion.data.sources import DataSourceError
from stochmotion.training.run import train
from stochmotion.training.rundir import run_status

SCHEMES = methods.schemes(conf=Path(__file__).resolve().parents[2] / "conf")  # conf/conditioning/*.yaml
BAD_FILE = "S6/eating_2.txt"


def release_with(tmp_path: Path, name: str, content: str | None = None, **files) -> Path:
    """The small Human3.6M release as a zip with BAD_FILE's lines edited by `content`."""
    release: dict[str, np.ndarray | str | bytes] = dict(small_h36m_files())
    if content is not None:
        release[BAD_FILE] = content
    release.update(files)
    return write_release(tmp_path / name, release, as_zip=True, prefix="h3.6m/dataset/")


def good_lines() -> list[str]:
    return format_rows(small_h36m_files()[BAD_FILE]).decode().splitlines()


def edited(line: int, edit) -> str:
    """BAD_FILE's text with its 1-based `line` replaced by edit(line's text)."""
    lines = good_lines()
    lines[line - 1] = edit(lines[line - 1])
    return "\n".join(lines) + "\n"


def bad_source(case: str, tmp_path: Path) -> Path:
    if case == "non-numeric":
        return release_with(tmp_path, case, edited(3, lambda text: "abc," + text.split(",", 1)[1]))
    if case == "wrong column count":
        return release_with(tmp_path, case, edited(5, lambda text: text.rsplit(",", 1)[0]))
    if case == "nan":
        return release_with(tmp_path, case, edited(7, lambda text: "nan," + text.split(",", 1)[1]))
    if case == "empty file":
        return release_with(tmp_path, case, "")
    if case == "not the release layout":
        return write_release(tmp_path / case, {"notes/readme.txt": "hello\n"}, as_zip=True)
    if case == "truncated archive":
        source = release_with(tmp_path, case)
        truncate(source, keep=source.stat().st_size // 2)
        return source
    if case == "missing source":
        return tmp_path / "nowhere" / "h3.6m.zip"
    raise ValueError(case)


DATA_CASES = {  # case: what the error must say (besides the source)
    "non-numeric": f"{BAD_FILE}, line 3, column 1: expected a number, found 'abc'",
    "wrong column count": f"{BAD_FILE}, line 5: expected 99 comma-separated numbers, found 98",
    "nan": f"{BAD_FILE}, line 7, column 1: expected a finite number, found 'nan'",
    "empty file": f"{BAD_FILE}: file is empty",
    "not the release layout": "no file matches the h36m release layout",
    "truncated archive": "not a zip archive",
    "missing source": "does not exist",
}


@pytest.mark.parametrize("case", DATA_CASES)
def test_malformed_data_is_one_error_naming_file_and_line(case, tmp_path):
    source = bad_source(case, tmp_path)
    with in_process(), pytest.raises((DataFormatError, DataSourceError)) as error:
        train(compose_train(tmp_path / "run", "data=h36m", f"data.source={source}"))
    message = str(error.value)
    assert DATA_CASES[case] in message and str(source) in message
    assert "\n" not in message
    assert run_status(tmp_path / "run")["error"] == f"{type(error.value).__name__}: {message}"


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    return tiny_run(tmp_path_factory.mktemp("finished") / "run")


def copy_of(run_dir: Path, root: Path, name: str) -> Path:
    copy = root / name
    shutil.copytree(run_dir, copy)
    return copy


@pytest.mark.parametrize(
    "case, expected",
    [("truncated", "is not a readable checkpoint"), ("foreign", "is not a training checkpoint written by train.py")],
)
def test_resume_from_a_truncated_or_foreign_checkpoint_leaves_the_run_alone(finished_run, tmp_path, case, expected):
    run_dir = copy_of(finished_run, tmp_path, case)
    last = run_dir / "checkpoints" / "last.ckpt"
    if case == "truncated":
        truncate(last)
    else:
        foreign_checkpoint(last)
    before = tree(run_dir)
    with pytest.raises(ValueError, match=f"^resume: {re.escape(str(last))} {expected}"):
        train(OmegaConf.create({"resume": str(run_dir)}))
    assert tree(run_dir) == before
    assert run_status(run_dir)["status"] == "finished"


@pytest.fixture(scope="module")
def cli(finished_run, tmp_path_factory) -> tuple[Path, dict]:
    """The bad command lines, run once; each test below checks one of them."""
    root = tmp_path_factory.mktemp("cli")
    (root / "not-a-run").mkdir()
    foreign = copy_of(finished_run, root, "foreign") / "checkpoints" / "best.ckpt"
    foreign_checkpoint(foreign)
    source = bad_source("non-numeric", root)
    commands = {
        "unknown option": ("train.py", "conditioning=mixmatc"),
        "unknown key": ("train.py", "model.hidden_sise=3"),
        "resume not a run": ("train.py", f"resume={root / 'not-a-run'}"),
        "evaluate foreign": (
            "evaluate.py",
            f"run_dir={foreign.parents[1]}",
            f"checkpoint={foreign}",
            "inception=false",
            "quality=false",
        ),
        "bad data": ("train.py", *train_args(root / "bad-data", "data=h36m", f"data.source={source}")),
    }
    return root, run_all(commands, cwd=root)


def one_error_line(result) -> str:
    """The single `error: ...` line of a failed command that printed no traceback."""
    assert result.returncode == 1, tail(result)
    assert "Traceback" not in result.stderr, tail(result)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1, tail(result)
    return errors[0]


def test_an_unknown_config_option_lists_the_valid_choices(cli):
    root, results = cli
    result = results["unknown option"]
    assert result.returncode == 1
    assert "Could not find 'conditioning/mixmatc'" in result.stderr
    assert "Available options in 'conditioning':" in result.stderr
    assert all(f"\t{name}\n" in result.stderr for name in SCHEMES), result.stderr
    assert not (root / "runs").exists()


def test_an_unknown_key_is_named(cli):
    root, results = cli
    result = results["unknown key"]
    assert result.returncode == 1
    assert "Could not override 'model.hidden_sise'" in result.stderr
    assert "Key 'hidden_sise' is not in struct" in result.stderr
    assert not (root / "runs").exists()


def test_resume_of_a_directory_that_is_not_a_run(cli):
    root, results = cli
    error = one_error_line(results["resume not a run"])
    assert error == (
        f"error: resume: {root / 'not-a-run' / 'checkpoints' / 'last.ckpt'} not found; "
        f"{root / 'not-a-run'} is not a training run directory (it has no config.yaml)"
    )


def test_evaluate_a_foreign_checkpoint(cli):
    root, results = cli
    error = one_error_line(results["evaluate foreign"])
    assert "best.ckpt: not a readable checkpoint of a stochmotion model" in error
    assert not (root / "foreign" / "eval" / "metrics.json").exists()


def test_train_py_on_malformed_data(cli):
    root, results = cli
    error = one_error_line(results["bad data"])
    assert error.endswith(DATA_CASES["non-numeric"]) and "non-numeric" in error
    assert run_status(root / "bad-data")["status"] == "failed"
    assert not (root / "bad-data" / "metrics.json").exists()
