"""The package as tools and users see it: one copy of every module, a plain src layout, and a
non-editable install that trains, evaluates and reports from a checkout's root."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import copy_checkout

import stochmotion
import stochmotion.baselines
import stochmotion.metrics

ROOT = Path(__file__).resolve().parents[1]


def python(code: str, cwd: Path = ROOT, executable: str = sys.executable) -> subprocess.CompletedProcess:
    return subprocess.run([executable, "-c", code], cwd=cwd, capture_output=True, text=True)


def test_the_package_is_src_stochmotion_with_the_top_level_folders_linked_in():
    assert Path(stochmotion.__file__).resolve() == ROOT / "src" / "stochmotion" / "__init__.py"
    for folder, package in (("baselines", stochmotion.baselines), ("metrics", stochmotion.metrics)):
        link = ROOT / "src" / "stochmotion" / folder
        assert link.is_symlink() and link.resolve() == ROOT / folder
        assert Path(package.__file__).parent == link  # imported through the package, not the folder


@pytest.mark.parametrize("name", ["src.stochmotion", "src.stochmotion.model", "baselines", "metrics.cmd"])
def test_a_second_copy_of_the_package_cannot_be_imported_from_the_checkout(name):
    done = python(f"import sys; sys.path.insert(0, '.'); import {name}")
    assert done.returncode != 0
    assert "ImportError" in done.stderr and "import stochmotion" in done.stderr, done.stderr


def test_the_checkout_is_found_in_the_working_directory_or_stochmotion_root(tmp_path, monkeypatch):
    from stochmotion.project import ProjectRootError, project_root

    monkeypatch.delenv("STOCHMOTION_ROOT", raising=False)
    monkeypatch.chdir(ROOT)
    assert project_root() == ROOT
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ProjectRootError, match=r"no conf/train\.yaml, train\.py; run from the repository root"):
        project_root()
    monkeypatch.setenv("STOCHMOTION_ROOT", str(ROOT))
    assert project_root() == ROOT


@pytest.mark.slow
def test_a_non_editable_install_trains_evaluates_and_reports_from_a_checkout(tmp_path):
    checkout = copy_checkout(tmp_path / "checkout")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    bin_python = str(venv / "bin" / "python")
    site = python("import sysconfig; print(sysconfig.get_paths()['purelib'])", executable=bin_python).stdout.strip()
    # The dependencies come from this environment's site-packages, read as a plain path: its
    # .pth files (the editable install among them) are not processed in the new environment.
    ours = python("import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip()
    Path(site, "dependencies.pth").write_text(ours + "\n")
    install = subprocess.run(
        [bin_python, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", str(checkout)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert install.returncode == 0, install.stderr[-2000:]
    shutil.rmtree(checkout / "build", ignore_errors=True)
    shutil.rmtree(checkout / "src" / "stochmotion.egg-info", ignore_errors=True)
    where = python(
        "import stochmotion, stochmotion.baselines.yan as y; print(stochmotion.__file__); print(y.__file__)",
        cwd=checkout,
        executable=bin_python,
    )
    assert where.returncode == 0, where.stderr
    assert all(line.startswith(site) for line in where.stdout.split()), where.stdout  # the installed copy

    env = {**os.environ, "WANDB_MODE": "disabled", "STOCHMOTION_CACHE": str(tmp_path / "cache")}
    env.pop("STOCHMOTION_ROOT", None)
    run = tmp_path / "runs" / "yan"
    steps = [
        [
            "train.py",
            "experiment=smoke",
            "conditioning=yan",
            f"hydra.run.dir={run}",
            "model.hidden_size=16",
            "trainer.max_epochs=2",
            "data.windows_per_epoch=64",
            "data.val_windows=32",
            "trainer.enable_progress_bar=false",
        ],
        ["evaluate.py", f"run_dir={run}", "inception=false", "quality=false", "k=5", "n_conditions=8"],
        ["-m", "stochmotion.reports", "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "reports")],
    ]
    for step in steps:
        done = subprocess.run([bin_python, *step], cwd=checkout, env=env, capture_output=True, text=True)
        assert done.returncode == 0, f"{step[0]}: {done.stderr[-3000:]}"
    assert json.loads((run / "metrics.json").read_text())["global_step"] > 0
    table = (tmp_path / "reports" / "table1.md").read_text()
    assert "Yan" in table and "reported" in table  # our row, and the published rows of the checkout


def test_conf_composes_and_resolves_without_importing_the_training_code(tmp_path):
    """Hydra's plugin scan registers the resolvers (src/hydra_plugins/stochmotion_resolvers)."""
    code = f"""
import sys
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import read_write
with initialize_config_dir(config_dir={str(ROOT / "conf")!r}, version_base="1.3"):
    cfg = compose("train", return_hydra_config=True, overrides=["resume={tmp_path}/run"])
HydraConfig.instance().set_config(cfg)  # for the hydra: resolver in hydra.run.dir
with read_write(cfg.hydra):
    cfg.hydra.runtime.output_dir = cfg.hydra.run.dir  # what Hydra sets when the job starts
HydraConfig.instance().set_config(cfg)
print(cfg.run_dir)
print(cfg.hydra.output_subdir)
print(sorted(m for m in sys.modules if m.startswith("stochmotion.training.") or m == "stochmotion.model"))
"""
    done = python(code, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    run_dir, subdir, imported = done.stdout.strip().split("\n")
    assert run_dir.startswith(f"{tmp_path}/run/resumed/")  # stochmotion_run_dir
    assert subdir == ".hydra"  # stochmotion_on_rank_zero
    assert "stochmotion.training.run" not in imported and "stochmotion.model" not in imported


def test_run_directories_are_read_without_torch_lightning_or_hydra():
    """`stochmotion.training.rundir` (run_status, the file names) is standard library only."""
    heavy = "{'torch', 'lightning', 'omegaconf', 'hydra'}"
    done = python(
        f"import sys, stochmotion.training.rundir; print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy}))"
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"


def test_a_run_saved_before_the_modules_moved_still_resumes_with_its_callbacks_and_loggers(tmp_path):
    from hydra.utils import get_class
    from omegaconf import OmegaConf

    from stochmotion.training.resume import MOVED_TARGETS, load_run_config

    run = tmp_path / "run"
    run.mkdir()
    saved = {
        "run_dir": "/elsewhere/run",
        "callbacks": {name: {"_target_": f"stochmotion.callbacks.{name}"} for name in ("RNGState", "FiniteGuard")},
        "logger": {"csv": {"_target_": "stochmotion.loggers.ResumableCSVLogger", "save_dir": "/elsewhere/run"}},
        "curves": {"_target_": "stochmotion.training_curves.TrainingCurves"},
        "conditioning": {"_target_": "stochmotion.mixmatch.MixAndMatch"},  # the core did not move
    }
    OmegaConf.save(OmegaConf.create(saved), run / "config.yaml")
    cfg = load_run_config(run)
    targets = [
        cfg.callbacks.RNGState._target_,
        cfg.callbacks.FiniteGuard._target_,
        cfg.logger.csv._target_,
        cfg.curves._target_,
        cfg.conditioning._target_,
    ]
    for target in targets:
        get_class(target)  # each names a class that exists
        assert not any(target.startswith(old) for old in MOVED_TARGETS)
    assert cfg.logger.csv.save_dir == str(run.resolve())


def test_the_pre_commit_hooks_are_local_and_run_what_make_lint_runs():
    """.pre-commit-config.yaml fetches nothing and checks what CI's `make lint` checks."""
    import yaml

    config = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    assert [repo["repo"] for repo in config["repos"]] == ["local"]
    hooks = [hook["entry"].removeprefix(".venv/bin/python -m ").split() for hook in config["repos"][0]["hooks"]]
    makefile = (ROOT / "Makefile").read_text().split("\nlint:", 1)[1].split("\n\n", 1)[0]
    linted = [line.strip().removeprefix("$(PY) -m ").split() for line in makefile.splitlines()[1:]]
    assert [tool[:3] for tool in hooks] == [[w for w in tool if w != "$(LINT_PATHS)"][:3] for tool in linted], (
        hooks,
        linted,
    )
