"""One source of truth for methods (stochmotion.methods): conf/'s `report:` blocks and their readers."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import uuid
from pathlib import Path

import pytest
from conftest import copy_checkout, small_h36m_files, write_release

from stochmotion import methods
from stochmotion.drivers import reproduce
from stochmotion.drivers.sweeps import load_sweep
from stochmotion.reports import figures
from stochmotion.reports.tables import table1_spec, table2_spec, table3_spec

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"


def write_conf(tmp_path: Path, kind: str, name: str, text: str) -> Path:
    folder = tmp_path / "conf" / kind
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_every_reader_takes_its_methods_from_conf():
    schemes = methods.schemes(conf=CONF, ablations=True)
    assert set(schemes) == {p.stem for p in (CONF / "conditioning").glob("*.yaml")}
    variants = set(methods.ablations(conf=CONF))
    assert variants and set(methods.schemes(conf=CONF)) == set(schemes) - variants  # named, not by default
    assert {"yan_rank", "none_block", "barsoum_block", "barsoum_normal"} <= variants
    assert set(methods.baselines(conf=CONF)) == {p.stem for p in (CONF / "baseline").glob("*.yaml")}
    spec1, spec2, spec3 = table1_spec(), table2_spec(("walking",), ("80",)), table3_spec(("walking",), ("80",))
    assert spec1.rows == methods.rows_of("table1") and spec1.references == methods.references_of("table1")
    assert spec2.rows == methods.rows_of("table2") and spec3.rows == methods.rows_of("table3")
    # Table 3 mixes a baseline, the deterministic GRU and Mix-and-Match, in `order`.
    assert [m for m in spec3.rows if not methods.is_ablation(m)] == ["zero_velocity", "none", "mixmatch"]
    assert load_sweep("table1").methods == methods.schemes(["table1"])
    assert load_sweep("table23").methods == methods.schemes(["table2", "table3"])
    assert load_sweep("table23").baselines == ("zero_velocity",)
    assert load_sweep("fig56").methods == methods.schemes(["fig5", "fig6"])
    assert reproduce.trained_methods() == methods.schemes(["table1", "table2", "table3"])
    assert figures.label("mixmatch") == "Mix-and-Match" and methods.colour("yan") == "#1f77b4"
    assert figures.label("unknown_method") == "unknown_method"


def test_report_block_is_checked_and_never_reaches_the_class(tmp_path):
    write_conf(tmp_path, "conditioning", "a", "_target_: x.A\nreport:\n  label: A\n  order: 3\n  rows: [table1]\n")
    write_conf(tmp_path, "conditioning", "b", "_target_: x.B\n")  # no block: its name, order 100, nowhere
    write_conf(tmp_path, "baseline", "c", "_target_: x.C\nreport:\n  references: [table1]\n  order: 1\n")
    found = methods.registry(tmp_path / "conf")
    assert list(found) == ["c", "a", "b"] and found["b"].label == "b" and found["b"].rows == ()
    assert methods.rows_of("table1", tmp_path / "conf") == ("a",)
    assert methods.references_of("table1", tmp_path / "conf") == ("c",)
    assert methods.schemes(conf=tmp_path / "conf") == ("a", "b") and methods.baselines(conf=tmp_path / "conf") == ("c",)
    assert methods.strip_report({"_target_": "x.A", "report": {"label": "A"}, "alpha": 0.5}) == {
        "_target_": "x.A",
        "alpha": 0.5,
    }

    bad = write_conf(tmp_path, "conditioning", "d", "_target_: x.D\nreport:\n  rows: table1\n")
    with pytest.raises(ValueError, match=rf"{bad}: `report.rows` must be a list"):
        methods.registry(tmp_path / "conf")
    bad.write_text("_target_: x.D\nreport:\n  colour: red\n  tabels: [table1]\n")
    with pytest.raises(ValueError, match=rf"{bad}: unknown key\(s\) \['tabels'\]"):
        methods.registry(tmp_path / "conf")
    bad.unlink()
    write_conf(tmp_path, "baseline", "a", "_target_: x.A2\n")
    with pytest.raises(ValueError, match=r"\['a'\] named both in conditioning/ and baseline/"):
        methods.registry(tmp_path / "conf")


SCHEME = '''
"""A throwaway scheme for tests/test_registry.py: h_z = h_t + s * W z, s learned."""

import torch
from torch import Tensor, nn

from stochmotion.conditioning import Conditioning, ConditioningOutput


class ScaledNoise(Conditioning):
    def __init__(self, hidden_size: int, pose_size: int):
        super().__init__(hidden_size, pose_size)
        self.noise = nn.Linear(hidden_size, hidden_size, bias=False)
        self.scale = nn.Parameter(torch.ones(()))

    def _perturb(self, h: Tensor) -> Tensor:
        return h + self.scale * self.noise(torch.randn_like(h))

    def posterior(self, h_t: Tensor, h_future: Tensor | None) -> ConditioningOutput:
        return ConditioningOutput(self._perturb(h_t), h_t.new_zeros(h_t.shape[0]))

    def prior(self, h_t: Tensor, k: int, share_indices: bool = False, share_noise: bool = False) -> Tensor:
        return self._perturb(h_t.unsqueeze(1).expand(-1, k, -1))
'''

SMOKE = (
    "experiment=smoke",
    "data.n_predicted=8",
    "data.batch_size=16",
    "data.windows_per_epoch=32",
    "data.val_windows=16",
    "model.hidden_size=16",
    "trainer.max_epochs=2",
    "trainer.enable_progress_bar=false",
    "trainer.enable_model_summary=false",
    "callbacks.periodic_checkpoint.every_n_train_steps=2",
    "callbacks=[default,training_curves]",
    "callbacks.training_curves.every_n_train_steps=2",
    "callbacks.training_curves.n_conditions=4",
    "callbacks.training_curves.k=3",
)


def test_a_scheme_added_as_two_files_trains_and_joins_sweeps_tables_and_figures(tmp_path):
    """One Python file in baselines/ and one YAML in conf/conditioning/: no reinstall, no other edit.

    The two files go into a copy of the checkout, whose package the commands import
    (PYTHONPATH), so that the tests running beside this one never see the new scheme.
    """
    checkout = copy_checkout(tmp_path / "checkout")
    name = f"scaled_{uuid.uuid4().hex[:8]}"
    label = f"Scaled noise {name[-8:]}"
    env = {
        **os.environ,
        "WANDB_MODE": "disabled",
        "PYTHONWARNINGS": "ignore",
        "PYTHONPATH": str(checkout / "src"),
        "STOCHMOTION_ROOT": str(checkout),
    }

    def run(*command: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, *command], cwd=checkout, env=env, capture_output=True, text=True, timeout=600
        )

    (checkout / "baselines" / f"{name}.py").write_text(SCHEME)
    (checkout / "conf" / "conditioning" / f"{name}.yaml").write_text(
        f"_target_: stochmotion.baselines.{name}.ScaledNoise\nreport:\n  label: {label}\n"
        f'  colour: "#8c564b"\n  order: 50\n  rows: [table1]\n  figures: [fig5, fig6]\n'
    )
    where = run("-c", f"import stochmotion.baselines.{name} as m; print(m.__file__)")
    assert where.stdout.strip() == str(checkout / "src" / "stochmotion" / "baselines" / f"{name}.py"), where.stderr
    # Table 1 has Human3.6M and CMU columns: a small Human3.6M release (tests/conftest.py).
    release = write_release(tmp_path / "h36m", small_h36m_files(), as_zip=True, prefix="h3.6m/dataset/")
    run_dir = tmp_path / "runs" / "h36m_run"
    trained = run(
        "train.py",
        f"conditioning={name}",
        "data=h36m",
        f"data.source={release}",
        "data.val_subjects=[11]",
        *SMOKE,
        f"hydra.run.dir={run_dir}",
        f"paths.cache_dir={tmp_path / 'cache'}",
    )
    assert trained.returncode == 0, trained.stderr[-3000:]
    assert (run_dir / "curves.csv").is_file() and (run_dir / "checkpoints" / "last.ckpt").is_file()
    evaluated = run(
        "evaluate.py",
        f"run_dir={run_dir}",
        "k=3",
        "n_conditions=4",
        "euler_k=3",
        "inception=false",
        "quality=false",
        f"paths.cache_dir={tmp_path / 'cache'}",
    )
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]

    listed = run("-m", "stochmotion.drivers.sweeps", "table1", "--scale", "smoke", "--dry-run")
    assert listed.returncode == 0, listed.stderr[-3000:]
    axis = listed.stdout.splitlines()[0]
    assert f"x conditioning yan,walker,barsoum,mixmatch,{name} x" in axis, axis
    dry_figures = run("-m", "stochmotion.drivers.sweeps", "fig56", "--scale", "smoke", "--dry-run")
    assert f",{name} x" in dry_figures.stdout.splitlines()[0]

    out = tmp_path / "report"
    reported = run("-m", "stochmotion.reports", "--runs", str(tmp_path / "runs"), "--out", str(out))
    assert reported.returncode == 0, reported.stderr[-3000:]
    table1 = (out / "table1.md").read_text()
    row = next(line for line in table1.splitlines() if line.startswith(f"| {label} "))
    diversity = row.split("|")[2].strip()  # Human3.6M's first column; the other schemes' rows stay empty
    assert float(diversity.split()[0].replace("±", "")) >= 0, row
    index = (out / "index.md").read_text()
    assert f"fig5 draws {label}" in index and f"fig6 draws {label}" in index, index
    assert label not in (out / "table2.md").read_text()  # not named in its report.rows
