"""last.ckpt is the latest state even after the monitored value stops improving; best.ckpt is a
state of the model's scheme in its final form."""

from typing import cast

import lightning as L
import torch
from torch.utils.data import Dataset

from stochmotion.training.callbacks import BestAndLastCheckpoint

STEPS, EPOCHS = 2, 4


class WorseEveryEpoch(L.LightningModule):
    """val/elbo rises every epoch, so the best checkpoint is the first epoch's."""

    def __init__(self):
        super().__init__()
        self.layer = torch.nn.Linear(2, 1)

    def training_step(self, batch, batch_idx):
        return self.layer(batch).square().mean()

    def validation_step(self, batch, batch_idx):
        self.log("val/elbo", float(self.current_epoch))

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def fit(callback: BestAndLastCheckpoint, validation: bool = True, module: L.LightningModule | None = None) -> None:
    rows = cast(Dataset[torch.Tensor], torch.randn(STEPS, 2))  # a tensor is a map-style dataset of its rows
    data = torch.utils.data.DataLoader(rows, batch_size=1)
    trainer = L.Trainer(
        max_epochs=EPOCHS,
        callbacks=[callback],
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        limit_val_batches=1 if validation else 0,
        num_sanity_val_steps=0,
    )
    trainer.fit(module or WorseEveryEpoch(), data, data if validation else None)


def saved_step(path) -> int:
    return torch.load(path, weights_only=False)["global_step"]


def test_last_checkpoint_follows_training_while_best_stays(tmp_path):
    # Lightning's own ModelCheckpoint(save_last=True) leaves last.ckpt at step STEPS here.
    fit(
        BestAndLastCheckpoint(
            dirpath=tmp_path, filename="best", monitor="val/elbo", mode="min", save_top_k=1, save_last=True
        )
    )
    assert saved_step(tmp_path / "best.ckpt") == STEPS  # the first epoch's
    assert saved_step(tmp_path / "last.ckpt") == EPOCHS * STEPS


def test_last_checkpoint_without_validation_is_written_at_every_epoch_end(tmp_path):
    fit(BestAndLastCheckpoint(dirpath=tmp_path, filename="best", save_top_k=1, save_last=True), validation=False)
    assert saved_step(tmp_path / "last.ckpt") == EPOCHS * STEPS


class CurriculumUntil:
    """A conditioning scheme stand-in whose curriculum ends at `epoch`."""

    def __init__(self, module: L.LightningModule, epoch: int):
        self.module, self.epoch = module, epoch

    def in_final_form(self) -> bool:
        return self.module.current_epoch >= self.epoch


def test_best_checkpoint_is_chosen_once_the_curriculum_is_over(tmp_path):
    module = WorseEveryEpoch()  # left alone, best.ckpt would be the first epoch's
    module.conditioning = CurriculumUntil(module, epoch=2)
    callback = BestAndLastCheckpoint(
        dirpath=tmp_path, filename="best", monitor="val/elbo", mode="min", save_top_k=1, save_last=True
    )
    fit(callback, module=module)
    assert saved_step(tmp_path / "best.ckpt") == 3 * STEPS  # the first epoch in final form
    assert saved_step(tmp_path / "last.ckpt") == EPOCHS * STEPS
    assert callback.best_model_score == 2.0


def test_the_private_lightning_methods_it_relies_on_keep_their_signatures():
    """BestAndLastCheckpoint overrides one private ModelCheckpoint method and calls four: a Lightning
    release that renames or changes them fails here by name, besides the behaviour tests above."""
    import inspect

    from lightning.pytorch.callbacks import ModelCheckpoint

    relied_on = {
        "_save_topk_checkpoint": ["self", "trainer", "monitor_candidates"],
        "_save_last_checkpoint": ["self", "trainer", "monitor_candidates"],
        "_monitor_candidates": ["self", "trainer"],
        "_should_skip_saving_checkpoint": ["self", "trainer"],
        "_should_save_on_train_epoch_end": ["self", "trainer"],
    }
    for name, parameters in relied_on.items():
        assert hasattr(ModelCheckpoint, name), f"ModelCheckpoint.{name} is gone"
        assert list(inspect.signature(getattr(ModelCheckpoint, name)).parameters) == parameters, name
