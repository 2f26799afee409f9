"""Scales (stochmotion.scales): each experiment of conf/experiment/ holds its scale, evaluation included.

The loader is checked against Hydra's own composition on every experiment file; the drivers'
dry runs against the commands they printed when the scales were a dictionary in Python
(tests/fixtures/dry_runs/); evaluate.py's use of a run's `eval:` block in tests/test_evaluate_cli.py.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from stochmotion import scales
from stochmotion.drivers import reproduce, sweeps
from stochmotion.evaluators import cli
from stochmotion.evaluators.action import ActionClassifierConfig, cache_key
from stochmotion.evaluators.quality import QualityClassifierConfig

ROOT = Path(__file__).resolve().parents[1]
DRY_RUNS = ROOT / "tests" / "fixtures" / "dry_runs"
UPDATE = "STOCHMOTION_UPDATE_DRY_RUNS"  # =1: write the fixtures from what the drivers print now


def test_every_experiment_loads_with_the_blocks_hydra_composes_into_its_runs():
    names = scales.experiments()
    assert set(names) >= {"cpu_small", "cpu_long", "cpu_long_short_tf", "paper", "paper_h36m", "smoke", "tiny"}
    options = scales.eval_options()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        for name in names:
            cfg = OmegaConf.to_container(compose("train", overrides=[f"experiment={name}", "run_dir=/r"]))
            assert isinstance(cfg, dict)
            block = scales.eval_block(name)
            assert (cfg.get("eval") or {}) == block and set(block) <= options, name  # no block: none
            assert cfg.get("scale") == scales.experiment(name).get("scale"), name
    # Inherited: the settings of cpu_long and the paper's datasets evaluate as their parent does.
    assert scales.eval_block("cpu_long_short_tf_h256") == scales.eval_block("cpu_long")
    assert scales.eval_block("paper_cmu")["quality_n"] == scales.eval_block("paper")["quality_n"] == 25000
    assert scales.eval_block("tiny") == scales.eval_block("smoke")


def test_the_scales_are_the_experiments_with_a_scale_block():
    assert scales.available() == ("cpu_long", "cpu_small", "paper", "position_protocol", "smoke")
    assert scales.load("position_protocol").protocol == "positions" and scales.load("cpu_small").protocol == "paper"
    smoke = scales.load("smoke")
    assert smoke.experiment == "smoke" and smoke.seeds == "0" and "model.hidden_size=16" in smoke.train
    assert smoke.evaluate == ("k=4", "n_conditions=6", "euler_k=4", "inception=false", "quality=false")
    assert scales.load("paper").seeds == "0,1,2" and "quality_n=25000" in scales.load("paper").evaluate
    long = scales.load("cpu_long")
    assert long.settings == ("cpu_long", "cpu_long_short_tf") and long.extra_settings == ("cpu_long_short_tf_h256",)
    assert scales.load("cpu_small").curves == (
        "--n-conditions",
        "50",
        "--k",
        "50",
        "--quality-n",
        "500",
        "--quality-epochs",
        "5",
    )
    with pytest.raises(
        ValueError, match="no scale 'cpu_long_short_tf'.*cpu_long, cpu_small, paper, position_protocol, smoke"
    ):
        scales.load("cpu_long_short_tf")  # a setting of cpu_long, not a scale of its own


DRIVERS = {
    "reproduce_cpu_small_all": ("reproduce", "--scale", "cpu_small", "--dataset", "all"),
    "reproduce_cpu_long_h36m": ("reproduce", "--scale", "cpu_long", "--dataset", "h36m"),
    "reproduce_cpu_long_h256": (
        "reproduce",
        "--scale",
        "cpu_long",
        "--dataset",
        "h36m",
        "--settings",
        "cpu_long_short_tf_h256",
    ),
    "reproduce_smoke_all": ("reproduce", "--scale", "smoke", "--dataset", "all"),
    "reproduce_smoke_args": (
        "reproduce",
        "--scale",
        "smoke",
        "--dataset",
        "h36m",
        "--eval-arg",
        "k=3",
        "--train-arg",
        "foo=1",
    ),
    "reproduce_paper_h36m": ("reproduce", "--scale", "paper", "--dataset", "h36m"),
    **{
        f"sweeps_{sweep}_{scale}": ("sweeps", sweep, "--scale", scale)
        for sweep, scale in [
            ("table1", "cpu_small"),
            ("table1", "paper"),
            ("table1", "smoke"),
            ("table23", "cpu_small"),
            ("table23", "cpu_long"),
            ("fig56", "cpu_small"),
            ("fig56", "paper"),
            ("fig56", "smoke"),
        ]
    },
}


@pytest.mark.parametrize("case", sorted(DRIVERS))
def test_the_drivers_print_the_commands_they_printed_when_scales_were_python(case, tmp_path, capsys):
    """The fixtures are the dry runs of the commit before the scales moved into conf/experiment/.

    A scheme or baseline added to conf/ adds commands: regenerate them with STOCHMOTION_UPDATE_DRY_RUNS=1.
    """
    driver, *args = DRIVERS[case]
    main = reproduce.main if driver == "reproduce" else sweeps.main
    runs, out = tmp_path / "runs", tmp_path / "out"
    assert main([*args, "--dry-run", "--runs", str(runs), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for value, name in ((sys.executable, "PYTHON"), (str(runs), "RUNS"), (str(out), "OUT"), (str(ROOT), "ROOT")):
        printed = printed.replace(value, name)
    stamp = next((part.split("/")[2] for part in printed.split() if part.startswith("hydra.sweep.dir=RUNS/")), None)
    printed = printed.replace(stamp, "STAMP") if stamp else printed
    if os.environ.get(UPDATE):
        (DRY_RUNS / f"{case}.txt").write_text(printed)
    assert printed == (DRY_RUNS / f"{case}.txt").read_text()


def test_the_evaluator_sizes_are_yaml_and_the_cpu_ones_the_classifiers_defaults():
    assert scales.evaluator_names() == ("cpu", "paper")
    cpu, paper = scales.evaluator_sizes("cpu"), scales.evaluator_sizes("paper")
    action = ActionClassifierConfig(**cpu["action"])
    assert action == ActionClassifierConfig() and QualityClassifierConfig(**cpu["quality"]) == QualityClassifierConfig()
    assert cache_key({}, action, 0, "action") == cache_key({}, ActionClassifierConfig(), 0, "action")  # the cache holds
    assert ActionClassifierConfig(**paper["action"]) == ActionClassifierConfig(
        channels=(64, 32, 32, 64, 128, 256), hidden=256, dropout=0.5, epochs=30, lr=1e-3,
        n_train_windows=50_000, n_val_windows=5000,
    )  # fmt: skip
    assert QualityClassifierConfig(**paper["quality"]) == QualityClassifierConfig(
        n_per_class=25_000, hidden_size=512, epochs=20, batch_size=128
    )
    with pytest.raises(ValueError, match="no evaluator sizes 'gpu'.*available: cpu, paper"):
        scales.evaluator_sizes("gpu")
    with pytest.raises(SystemExit):  # argparse: not one of the choices
        cli.action_main(["--dataset", "h36m", "--scale", "gpu"])


def test_a_run_gives_its_eval_block_to_the_options_the_command_line_leaves(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    block = {"k": 4, "n_conditions": 6, "quality": False, "evaluators": "paper"}
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"run_dir": str(run_dir), "eval": block}))
    options = {"k": 50, "n_conditions": 50, "euler_k": 50, "inception": True, "quality": True}
    cfg = OmegaConf.create({"run_dir": str(run_dir), "scale": None, **options})
    cfg.evaluators = scales.evaluator_sizes("cpu")
    OmegaConf.set_struct(cfg, True)
    merged = scales.with_eval_options(cfg, [f"run_dir={run_dir}", "k=3"])
    assert (merged.k, merged.n_conditions, merged.quality) == (50, 6, False)  # k: the command line's (cfg's)
    assert merged.evaluators.action.hidden == 256 and cfg.evaluators.action.hidden == 128  # cfg is left as it was
    assert scales.with_eval_options(cfg, ["evaluators=cpu"]).evaluators.action.hidden == 128
    cfg.scale = "smoke"  # an experiment's block instead of the run's
    assert scales.with_eval_options(cfg).k == 4 and scales.with_eval_options(cfg).evaluators.action.hidden == 128
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"run_dir": str(run_dir), "eval": {"kk": 3}}))
    cfg.scale = None
    with pytest.raises(ValueError, match=r"config.yaml: \['kk'\] in `eval:` are not options of evaluate.py"):
        scales.with_eval_options(cfg)
    (run_dir / "config.yaml").write_text(yaml.safe_dump({"run_dir": str(run_dir)}))  # a run saved before `eval:`
    assert scales.with_eval_options(cfg) == cfg


def test_a_bad_scale_block_is_an_error_naming_its_file(tmp_path):
    conf = tmp_path / "conf"
    (conf / "experiment").mkdir(parents=True)
    shutil.copy(ROOT / "conf" / "evaluate.yaml", conf)
    write = lambda name, text: (conf / "experiment" / f"{name}.yaml").write_text(text)  # noqa: E731
    write("base", "eval: {k: 7}\nscale: {seeds: [1, 2], train: [a=1]}\n")
    write("child", "defaults:\n  - base\n  - override /data: h36m\neval: {n_conditions: 3}\n")
    assert scales.available(conf) == ("base",) and scales.eval_block("child", conf) == {"k": 7, "n_conditions": 3}
    assert scales.load("base", conf).seeds == "1,2" and scales.load("base", conf).train == ("a=1",)
    write("typo", "scale: {seed: 1}\n")
    with pytest.raises(ValueError, match=r"typo.yaml: unknown key\(s\) \['seed'\] in `scale:`"):
        scales.load("typo", conf)
    write("typo", "scale: {protocol: pose}\n")
    with pytest.raises(
        ValueError, match=r"typo.yaml: `scale.protocol: pose`; expected one of \['paper', 'positions'\]"
    ):
        scales.load("typo", conf)
    write("typo", "eval: {k: [1, 2]}\n")
    with pytest.raises(ValueError, match=r"typo.yaml: `eval.k` must be a plain value"):
        scales.eval_block("typo", conf)
    write("loop", "defaults:\n  - loop\n")
    with pytest.raises(ValueError, match="its defaults come back to itself"):
        scales.experiment("loop", conf)
    with pytest.raises(ValueError, match="no experiment 'absent'"):
        scales.experiment("absent", conf)
