"""Checkpoints hold the network under "network."; the ones written before the network was a
submodule of the Backbone (every committed fixture) load and resume training (`network_layout`)."""

from pathlib import Path

import lightning as L
import pytest
import torch

from stochmotion.data.datamodule import MotionDataModule
from stochmotion.model import Backbone, network_layout

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "schemes" / "mixmatch.ckpt"


def flat_checkpoint() -> dict:
    state = torch.load(FIXTURE, map_location="cpu", weights_only=True)
    assert not any(key.startswith("network.") for key in state["state_dict"]), "the fixture has the old layout"
    return state


def test_a_new_checkpoint_holds_the_network_under_its_prefix():
    model = Backbone({"_target_": "stochmotion.mixmatch.MixAndMatch"}, hidden_size=8, n_predicted=3)
    state = model.state_dict()
    assert state and all(key.startswith("network.") for key in state)
    assert network_layout(state) == state  # already in today's layout: unchanged


def test_an_old_checkpoint_is_moved_into_today_s_layout_before_it_loads():
    state = flat_checkpoint()
    old_keys = list(state["state_dict"])
    model = Backbone(**state["hyper_parameters"])
    model.on_load_checkpoint(state)  # what Lightning calls before load_state_dict
    assert list(state["state_dict"]) == [f"network.{key}" for key in old_keys]
    model.load_state_dict(state["state_dict"], strict=True)
    # Adam's state is kept by position in parameters(): today's order is the old one.
    names = [name for name, _ in model.named_parameters()]
    assert names == [key for key in state["state_dict"] if key in set(names)]
    saved = state["optimizer_states"][0]
    parameters = list(model.parameters())
    assert saved["param_groups"][0]["params"] == list(range(len(parameters)))
    assert saved["state"] and all(
        moments["exp_avg"].shape == parameters[index].shape for index, moments in saved["state"].items()
    )


def resume_one_step(checkpoint: Path) -> tuple[Backbone, L.Trainer]:
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    L.seed_everything(0)
    model = Backbone(**state["hyper_parameters"])
    datamodule = MotionDataModule(**state["datamodule_hyper_parameters"])
    trainer = L.Trainer(
        accelerator="cpu",
        devices=1,
        max_steps=state["global_step"] + 1,
        limit_val_batches=0,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    with pytest.warns(UserWarning, match="callbacks used to create the checkpoint"):  # the run's, not given here
        trainer.fit(model, datamodule=datamodule, ckpt_path=checkpoint)
    return model, trainer


@pytest.mark.usefixtures("one_thread")
def test_an_old_checkpoint_resumes_training_with_its_optimizer_state(tmp_path):
    state = flat_checkpoint()
    model, trainer = resume_one_step(FIXTURE)
    assert trainer.global_step == state["global_step"] + 1
    adam = trainer.optimizers[0].state
    steps = {float(adam[p]["step"]) for p in model.parameters() if p in adam}
    assert steps == {float(state["global_step"] + 1)}  # the saved moments were restored, then one step
    before = state["state_dict"]["pose_head.weight"]
    assert not torch.equal(model.network.pose_head.weight.detach(), before)  # it did train
    # The same checkpoint written in today's layout resumes to the same weights.
    moved = tmp_path / "moved.ckpt"
    torch.save({**state, "state_dict": network_layout(state["state_dict"])}, moved)
    again, _ = resume_one_step(moved)
    for key, value in model.state_dict().items():
        assert torch.equal(value, again.state_dict()[key]), key
