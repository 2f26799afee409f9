"""Held-out splits of the real-vs-generated classifier (`stochmotion.evaluators.quality`):
stratified per class, by whole groups of overlapping windows, or into k folds."""

from __future__ import annotations

import torch


def stratified_split(labels: torch.Tensor, held_out_fraction: float, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(train indices, held-out indices): round(fraction * n_c) of each class c held out, at random."""
    generator = torch.Generator().manual_seed(seed)
    train, held_out = [], []
    for value in labels.unique().tolist():
        members = torch.nonzero(labels == value).squeeze(1)
        members = members[torch.randperm(len(members), generator=generator)]
        n_held = int(round(held_out_fraction * len(members)))
        held_out.append(members[:n_held])
        train.append(members[n_held:])
    return torch.cat(train).sort().values, torch.cat(held_out).sort().values


def grouped_split(
    labels: torch.Tensor, groups: torch.Tensor, held_out_fraction: float, seed: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """(train indices, held-out indices): whole groups held out, in a seeded order, until the fraction is reached.

    Every class must end up on both sides of the split.
    """
    if groups.shape != labels.shape:
        raise ValueError(f"{len(groups)} group ids for {len(labels)} motions; give one per motion, real ones first")
    ids, members = groups.unique(return_inverse=True)
    order = torch.randperm(len(ids), generator=torch.Generator().manual_seed(seed))
    sizes = torch.bincount(members, minlength=len(ids))[order]
    n_groups = int((sizes.cumsum(0) < held_out_fraction * len(labels)).sum()) + 1
    held = torch.isin(members, order[:n_groups])
    train_idx, held_idx = torch.nonzero(~held).squeeze(1), torch.nonzero(held).squeeze(1)
    for value in labels.unique().tolist():
        if not ((labels[train_idx] == value).any() and (labels[held_idx] == value).any()):
            raise ValueError(
                f"holding out {n_groups} of {len(ids)} groups leaves class {value} on one side of the split only; "
                "give more, smaller groups"
            )
    return train_idx, held_idx


def fold_splits(
    labels: torch.Tensor, groups: torch.Tensor, folds: int, seed: int
) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """[(train indices, held-out indices)] of `folds` folds: the groups, in a seeded order, dealt out in turn."""
    if groups.shape != labels.shape:
        raise ValueError(f"{len(groups)} group ids for {len(labels)} motions; give one per motion, real ones first")
    ids, members = groups.unique(return_inverse=True)
    if len(ids) < folds:
        raise ValueError(f"{len(ids)} groups cannot fill {folds} folds")
    order = torch.randperm(len(ids), generator=torch.Generator().manual_seed(seed))
    fold_of_group = torch.empty(len(ids), dtype=torch.long)
    fold_of_group[order] = torch.arange(len(ids)) % folds
    fold = fold_of_group[members]  # (2N,)
    splits = []
    for k in range(folds):
        train_idx, held_idx = torch.nonzero(fold != k).squeeze(1), torch.nonzero(fold == k).squeeze(1)
        for value in labels.unique().tolist():
            if not ((labels[train_idx] == value).any() and (labels[held_idx] == value).any()):
                raise ValueError(f"fold {k} of {folds} leaves class {value} on one side; give more, smaller groups")
        splits.append((train_idx, held_idx))
    return splits


def _describe_split(groups: torch.Tensor | None, splits: list[tuple[torch.Tensor, torch.Tensor]]) -> str:
    if groups is None:
        return "stratified, single motions"
    held = [len(groups[h].unique()) for _, h in splits]
    if len(splits) == 1:
        return f"whole groups: {held[0]} of {len(groups.unique())} held out"
    n_groups = len(groups.unique())
    return (
        f"{len(splits)} folds of whole groups, each held out once ({min(held)}-{max(held)} of {n_groups} groups a fold)"
    )
