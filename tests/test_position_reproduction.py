"""The position protocol's reproduction (`--scale position_protocol`, SPEC 4.4) end to end, small:
a run trained on a miniature release, evaluated by the protocol, archived and tabled beside zero
velocity; a second invocation only reports."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import pytest
from conftest import H36M_CONSTANT, release_rows, write_release
from scripts import run_script

from stochmotion.data.root_rotation import representation
from stochmotion.drivers import reproduce
from stochmotion.drivers.record import read_log
from stochmotion.training.rundir import POSITIONS_FILE

ROOT = Path(__file__).resolve().parents[1]
# S1 trains (two actions, for the FID's classifier), S5 validates (the miniature's own split),
# S9 and S11 test: 5 or 6 windows each.
FILES = {
    "S1/walking_1.txt": (400, 1),
    "S1/eating_1.txt": (300, 5),
    "S5/walking_1.txt": (300, 2),
    "S9/walking_1.txt": (250, 3),
    "S11/eating_1.txt": (275, 4),
}
TINY = [  # seconds-long training: the machinery, not the numbers
    "trainer.max_steps=3",
    "model.hidden_size=8",
    "model.compile=false",
    "data.batch_size=4",
    "data.windows_per_epoch=8",
    "data.val_windows=4",
    "data.val_subjects=[5]",
    "trainer.check_val_every_n_epoch=1",
    "callbacks.periodic_checkpoint.every_n_train_steps=2",
    "logger=csv",
]


@pytest.fixture(scope="module")
def release(tmp_path_factory) -> Path:
    files = {name: release_rows(n, 99, seed, H36M_CONSTANT) / 20 for name, (n, seed) in FILES.items()}
    return write_release(tmp_path_factory.mktemp("src"), files, as_zip=True, prefix="h3.6m/dataset/")


def test_the_position_protocol_trains_evaluates_archives_and_tables_every_run(release, tmp_path):
    runs, out = tmp_path / "runs", tmp_path / "out"
    args = [
        "--scale",
        "position_protocol",
        "--methods",
        "none",
        "--source",
        f"h36m_positions={release}",
        "--runs",
        str(runs),
        "--out",
        str(out),
        *(f"--train-arg={override}" for override in TINY),
    ]
    env = {**os.environ, "STOCHMOTION_CACHE": str(tmp_path / "cache"), "WANDB_MODE": "disabled"}
    done = run_script(["-m", "stochmotion.drivers.reproduce", *args], cwd=ROOT, env=env)
    assert done.returncode == 0, done.stderr[-3000:]

    run = reproduce.run_dir(runs, "h36m_positions", "none", 0, "position_protocol")
    baseline = reproduce.baseline_dir(runs, "h36m_positions", "zero_velocity")
    record = json.loads((run / POSITIONS_FILE).read_text())
    assert record["method"] == "none" and record["training_seed"] == 0 and record["global_step"] == 3
    assert record["representation"] == representation("quaternions", "relative") and record["k"] == 50
    assert record["windows"]["all"] == 5 + 6  # S9 250 frames: starts 0..100; S11 275: 0..125
    zero = json.loads((baseline / POSITIONS_FILE).read_text())
    assert zero["representation"] == "positions" and zero["training_seed"] is None
    assert zero["metrics"]["all"]["apd"] == 0.0
    assert record["metrics"]["all"]["fid"] > 0 and zero["fid_classifier"] == record["fid_classifier"]  # one classifier
    # The archive keeps the records and the runs' small files, never a checkpoint.
    archived = out / reproduce.ARCHIVE / "h36m_positions"
    assert json.loads((archived / "position_protocol" / "none-seed0" / POSITIONS_FILE).read_text()) == record
    assert (archived / "zero_velocity" / POSITIONS_FILE).is_file() and (
        archived / "position_protocol" / "none-seed0" / "config.yaml"
    ).is_file()
    assert not list((out / reproduce.ARCHIVE).rglob("*.ckpt"))
    rows = {row["method"]: row for row in csv.DictReader(open(out / "table.csv"))}
    assert float(rows["none"]["all/ade"]) == pytest.approx(record["metrics"]["all"]["ade"], abs=5e-4)
    assert float(rows["zero_velocity"]["all/fde"]) == pytest.approx(zero["metrics"]["all"]["fde"], abs=5e-4)
    assert (out / "fig_apd_ade.png").stat().st_size > 0 and (out / "REPRODUCTION.md").is_file()
    # The samples figure from the runs' own samples, which stay beside them (poses: not archived).
    assert (out / "fig_samples.png").stat().st_size > 0 and (run / "position_samples.npz").is_file()
    assert not list((out / reproduce.ARCHIVE).rglob("*.npz"))

    # Done already: the second invocation only reports.
    again = run_script(["-m", "stochmotion.drivers.reproduce", *args], cwd=ROOT, env=env)
    assert again.returncode == 0, again.stderr[-3000:]
    entries = read_log(runs)
    last = [e for e in entries if e["invocation"] == entries[-1]["invocation"] and e.get("event") == "step"]
    assert [e["step"] for e in last] == ["report"]
