"""The Human3.6M position protocol's metrics (SPEC 4.4, 5) of one predictor over all its test windows.

    python -m stochmotion.evaluation.positions --baseline zero_velocity --source h3.6m.zip \
        --out runs/position_protocol/h36m_positions/zero_velocity/position_protocol.json
    python -m stochmotion.evaluation.positions --run RUN_DIR --out RUN_DIR/position_protocol.json

(`make reproduce-positions` runs both for every scheme.) Beside the record it writes
`position_samples.npz`: the first samples of a few windows, for the samples figure (poses of
the dataset, so it stays beside the run and is never archived).

`evaluate_positions` samples K futures (default 50) of every test window of the data module
(`data=h36m_positions`) from its observed quaternions, turns them into the protocol's 48-vectors
(`stochmotion.data.positions.protocol_positions`, the root's orientation continued from the
window's last observed frame) and scores them against the windows' true futures:

- APD: mean distance over the K(K-1)/2 pairs of whole flattened futures (100 x 48 values);
- ADE / FDE: min over K of the mean (last) frame distance, a frame the flat 48-vector;
- MMADE / MMFDE: per future of the window's multimodal set (the test windows whose last observed
  48-vector is within 0.5 of its own, itself included: `multimodal_ground_truth`), min over K of
  its ADE / FDE, averaged over the set;

plus CMD (`stochmotion.metrics.CMD`, over the 100 predicted frames, classes the windows'
actions) and FID (`stochmotion.metrics.FrechetDistance` between the features of the windows'
true futures and of all their samples, from our action classifier of the protocol's positions,
`stochmotion.evaluators.position_action`; not comparable with BeLFusion's, which reads its own
classifier), each averaged over every window (HumanMAC, BeLFusion) and over the windows whose set
holds more than themselves (GSPS's script). A deterministic method gives K equal futures, as the
other evaluations sample it (zero velocity: APD 0); equal samples are converted once.

A predictor reads the observed frames in one of two spaces (`Predictor.space`): a trained run
its quaternions, whose positions come through forward kinematics, the root's orientation
continued from the window's last observed frame (its root rotations per-frame increments or
orientations relative to that frame: the run's `data.root_rotation`, the record's
"representation"); an untrained baseline (`--baseline`) by default the protocol's own
48-vectors, as the literature computes its zero velocity (the last observed 48-vector held).
`--space quaternions` gives a baseline the quaternions of conf/data/h36m_positions.yaml
instead, whose root is relative to the last observed frame: zero velocity then holds the body's
last observed heading (on the release's increments it would repeat the last observed increment,
and its body keep turning at the last observed rate).
Windows go through in chunks, so no more than `chunk` windows' samples are held at once. The
record (`position_protocol.json`) names the command, commit and machine, the checkpoint and its
training seed, and the FID classifier with its held-out accuracy.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from tqdm.auto import tqdm

from stochmotion import metrics as M
from stochmotion.data import positions
from stochmotion.data.datamodule import MotionDataModule
from stochmotion.data.position_facts import recorded, write_facts
from stochmotion.data.root_rotation import representation
from stochmotion.evaluation.predictors import SPACES, BaselinePredictor, Predictor, load_run
from stochmotion.evaluators.action import ActionClassifier
from stochmotion.evaluators.position_action import load_or_train_position_classifier, position_features
from stochmotion.files import atomic_path, shown_in
from stochmotion.methods import conf_dir, strip_report

METRICS, SUBSETS = positions.METRICS, positions.SUBSETS  # what a record holds
KEPT_WINDOWS, KEPT_SAMPLES = 4, 5  # the samples figure's windows and samples per window
SAMPLES_FILE = "position_samples.npz"  # beside a record: the kept samples (poses: never archived)
#: the 17 rows of the metrics' position layout: the root's (zero) row, then the protocol's 16 joints
LAYOUT_JOINTS = tuple(range(positions.N_VALUES // 3 + 1))


def with_root(joints16: torch.Tensor) -> torch.Tensor:
    """(..., 16, 3) root-relative positions -> (..., 17, 3) float64, the root's zero row first,
    the layout the metrics of `stochmotion.metrics` read with `joints=LAYOUT_JOINTS`."""
    joints16 = torch.as_tensor(joints16).double()
    return torch.cat((joints16.new_zeros(*joints16.shape[:-2], 1, 3), joints16), dim=-2)


def sample_positions(samples: torch.Tensor, initial: torch.Tensor, root: str = "increments") -> torch.Tensor:
    """(B, K, T, J, 4) quaternion futures -> (B, K, T, 16, 3) float64 protocol positions.

    initial: (B, 3, 3) the root's orientation at each window's last observed frame, which the
    samples' root rotations continue: per-frame increments or orientations relative to it (`root`,
    the data module's `root_rotation`). When a window's K samples are all equal (a deterministic
    method) its positions are computed once.
    """
    B, K = samples.shape[:2]
    assert initial.shape == (B, 3, 3), f"orientations {tuple(initial.shape)} for {B} windows"
    samples = samples.double().cpu()
    if torch.equal(samples, samples[:, :1].expand_as(samples)):
        once = positions.protocol_positions(samples[:, 0], initial=initial, root=root)  # (B, T, 16, 3)
        return once[:, None].expand(B, K, *once.shape[1:])
    return positions.protocol_positions(samples, initial=initial[:, None], root=root)


def _metrics(n_classes: int, n_features: int) -> dict:
    """A fresh metric of each name of `METRICS`, reading the layout of `with_root` (FID: features)."""
    joints = LAYOUT_JOINTS
    return {
        "apd": M.APD(joints=joints),
        "ade": M.ADE(joints=joints),
        "fde": M.FDE(joints=joints),
        "mmade": M.MMADE(joints=joints),
        "mmfde": M.MMFDE(joints=joints),
        "cmd": M.CMD(positions.N_PREDICTED, num_classes=n_classes, joints=joints),
        "fid": M.FrechetDistance(n_features),
    }


def _merged(groups: list[dict]) -> dict:
    """The metrics of disjoint groups of windows as one: each of the scored groups' states summed."""
    scored = [metrics for metrics in groups if metrics["ade"].update_called]
    total = {name: metric.clone() for name, metric in scored[0].items()}
    for metrics in scored[1:]:
        for name, metric in total.items():
            metric.merge_state(metrics[name])
    return total


def _value(metric) -> float | None:
    if not metric.update_called:
        return None
    value = metric.compute()
    return float(value["cmd"] if isinstance(value, dict) else value)


def _values(metrics: dict) -> dict[str, float | None]:
    return {name: _value(metric) for name, metric in metrics.items()}


def _update(metrics: dict, pred, truth, sets, actions, classifier: ActionClassifier | None) -> None:
    """One group's metrics updated with b windows: pred (b, K, 100, 17, 3), truth (b, 100, 17, 3),
    sets their multimodal futures, actions (b,)."""
    metrics["apd"].update(pred)
    metrics["ade"].update(pred, truth)
    metrics["fde"].update(pred, truth)
    metrics["mmade"].update(pred, sets)
    metrics["mmfde"].update(pred, sets)
    metrics["cmd"].update(pred, truth, actions)
    if classifier is not None:  # the features of the 16 joints, the root's zero row dropped
        metrics["fid"].update(position_features(classifier, truth[..., 1:, :]), real=True)
        k = pred.shape[1]
        if torch.equal(pred, pred[:, :1].expand_as(pred)):  # K equal samples: each embedded once
            generated = position_features(classifier, pred[:, 0, ..., 1:, :]).repeat_interleave(k, dim=0)
        else:
            generated = position_features(classifier, pred[..., 1:, :].flatten(0, 1))
        metrics["fid"].update(generated, real=False)


def kept_windows(n_windows: int, n: int = KEPT_WINDOWS) -> list[int]:
    """The windows whose samples `evaluate_positions` keeps for the samples figure: n spread evenly."""
    return sorted(set(np.linspace(0, n_windows - 1, min(n, n_windows)).round().astype(int).tolist()))


def evaluate_positions(
    predictor: Predictor,
    datamodule: MotionDataModule,
    k: int = 50,
    chunk: int = 16,
    seed: int = 0,
    classifier: ActionClassifier | None = None,
) -> dict:
    """APD, ADE, FDE, MMADE, MMFDE, CMD and FID of `predictor` over every test window of `datamodule`.

    The data module is the position protocol's (`data=h36m_positions`); the predictor maps
    observed quaternions (B, t, J, 4) to K futures (B, K, 100, J, 4), or positions to positions
    (`Predictor.space`). `classifier`: the FID's (`load_or_train_position_classifier`); without
    one the FID is None. Returns {"k", "seed", "space", "representation",
    "windows": counts per subject, "all", "with_neighbours", "alone", "multimodal_set_size":
    mean, "metrics": {"all": {...}, "with_neighbours": {...}}, "samples": the `kept_windows`'
    observed, true and first `KEPT_SAMPLES` sampled positions (float32 arrays, for the figure;
    not part of the record)}, metres.
    """
    release = datamodule.load_release()
    windows = datamodule.test_windows()
    if not windows:
        raise ValueError(f"{datamodule.source}: the position protocol finds no test windows")
    sequences = positions.sequence_positions(release, windows)  # forward kinematics once, for both
    multimodal = positions.multimodal_ground_truth(positions.last_observed_poses(release, windows, sequences=sequences))
    windowed = positions.window_positions(release, windows, sequences=sequences)  # (W, 125, 16, 3)
    observed, futures = windowed[:, : positions.N_OBSERVED], windowed[:, positions.N_OBSERVED :]
    orientations = positions.last_observed_orientations(release, windows)  # (W, 3, 3)
    sizes = multimodal.sizes
    n_classes = len(release.actions)  # CMD per action, weighted by its share of the windows
    n_features = classifier.config.hidden if classifier is not None else 1
    # Each window is scored once, in one of two disjoint groups; "all" is their merged states.
    groups = {"with_neighbours": _metrics(n_classes, n_features), "alone": _metrics(n_classes, n_features)}
    kept = kept_windows(len(windows))
    kept_samples: dict[int, torch.Tensor] = {}  # window -> its first KEPT_SAMPLES samples' positions
    torch.manual_seed(seed)
    with torch.no_grad():
        for batch in tqdm(datamodule.test_dataloader(), desc=f"{predictor.name}: position protocol", unit="batch"):
            for part in torch.arange(len(batch["window"])).split(chunk):
                index = batch["window"][part]  # (b,) window indices
                if predictor.space == "positions":
                    seen = torch.from_numpy(observed[index.numpy()])  # (b, 25, 16, 3)
                else:
                    seen = batch["observed"][part]  # (b, t, J, 4)
                samples = predictor.sample(seen, k, positions.N_PREDICTED)
                assert samples.shape[:3] == (len(index), k, positions.N_PREDICTED), (
                    f"{predictor.name} gave samples {tuple(samples.shape)} for {len(index)} windows, "
                    f"K = {k}, {positions.N_PREDICTED} frames"
                )
                if predictor.space == "positions":
                    pred = with_root(samples)  # (b, K, 100, 17, 3)
                else:
                    pred = with_root(sample_positions(samples, orientations[index], datamodule.root_rotation))
                truth = with_root(torch.from_numpy(futures[index.numpy()]))  # (b, 100, 17, 3)
                kept_samples |= {i: pred[j, :KEPT_SAMPLES, :, 1:] for j, i in enumerate(index.tolist()) if i in kept}
                neighboured = torch.from_numpy(sizes[index.numpy()] > 1)
                for group, mask in (("with_neighbours", neighboured), ("alone", ~neighboured)):
                    if mask.any():
                        sets = [with_root(torch.from_numpy(futures[multimodal.sets[i]])) for i in index[mask].tolist()]
                        actions = batch["action"][part][mask]
                        _update(groups[group], pred[mask], truth[mask], sets, actions, classifier)
    return {
        "k": k,
        "seed": seed,
        "space": predictor.space,
        "representation": representation(predictor.space, datamodule.root_rotation),
        "windows": {**positions.window_counts(windows), "all": len(windows)},
        "with_neighbours": multimodal.n_with_neighbours,
        "alone": multimodal.n_alone,
        "multimodal_set_size": float(sizes.mean()),
        "metrics": {
            "all": _values(_merged(list(groups.values()))),
            "with_neighbours": _values(groups["with_neighbours"]),
        },
        "samples": {
            "observed": observed[kept],
            "truth": futures[kept],
            "samples": torch.stack([kept_samples[i] for i in kept]).float().numpy(),
            "windows": np.array([f"{windows[i].key}@{windows[i].start}" for i in kept]),
        },
    }


# ----------------------------------------------------------------------------- command line


def baseline_and_data(
    name: str, source: str | None = None, cache_dir: str | None = None, space: str = "positions"
) -> tuple[Predictor, MotionDataModule]:
    """conf/baseline/<name>.yaml's baseline, sampling in `space`, and the data module of
    conf/data/h36m_positions.yaml (its `source` unless one is given)."""
    overrides = [f"baseline={name}", f"data={positions.DATASET}"] + ([f"data.source={source}"] if source else [])
    if cache_dir:
        overrides.append(f"paths.cache_dir={cache_dir}")
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=overrides)
    baseline = BaselinePredictor(instantiate(strip_report(cfg.baseline)), space)
    return baseline, instantiate(cfg.data, _convert_="all")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.evaluation.positions", description=__doc__)
    method = parser.add_mutually_exclusive_group(required=True)
    method.add_argument("--baseline", help="an untrained baseline of conf/baseline/, e.g. zero_velocity")
    method.add_argument("--run", type=Path, help="a training run whose config has data=h36m_positions")
    parser.add_argument(
        "--source", help="the release (h3.6m.zip); when omitted, a run's own data.source or conf/data's"
    )
    parser.add_argument(
        "--space",
        choices=SPACES,
        help="what a baseline reads and repeats: the protocol's 48-vectors (default, as the literature) or "
        "quaternions; a run samples in the space it was trained in",
    )
    parser.add_argument("--checkpoint-choice", default="last", choices=("last", "best"), help="a run's checkpoint")
    parser.add_argument("--cache-dir", default=None, help="where the prepared release is cached")
    parser.add_argument("--k", type=int, default=50, help="samples per window")
    parser.add_argument("--chunk", type=int, default=16, help="windows sampled at once, each with its K samples")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--no-fid",
        action="store_true",
        help="skip the FID (and the action classifier it reads, trained once and cached)",
    )
    parser.add_argument("--out", type=Path, required=True, help="the JSON file to write")
    args = parser.parse_args(argv)
    if args.run is not None and args.space is not None:
        parser.error(f"--space {args.space} applies to --baseline: a run samples in the space it was trained in")
    predictor: Predictor
    if args.run is not None:
        trained, datamodule, run_metrics, _ = load_run(args.run, None, args.source, args.checkpoint_choice)
        predictor = trained
        if args.cache_dir:
            datamodule.cache_dir = args.cache_dir
        if datamodule.dataset != positions.DATASET:
            print(
                f"error: {args.run} was trained on data={datamodule.dataset}, not {positions.DATASET}", file=sys.stderr
            )
            return 1
        provenance = {
            "run": str(args.run),
            "checkpoint": str(trained.checkpoint),
            "training_seed": run_metrics.get("seed"),
            "global_step": run_metrics.get("global_step"),
        }
    else:
        predictor, datamodule = baseline_and_data(args.baseline, args.source, args.cache_dir, args.space or "positions")
        provenance = {"training_seed": None}
    started = time.perf_counter()
    classifier = None
    if not args.no_fid:  # cached beside the prepared release (<cache_dir>/evaluators/)
        classifier = load_or_train_position_classifier(datamodule.load_release(), datamodule.cache_dir)
        provenance["fid_classifier"] = classifier.identity()
    result = evaluate_positions(predictor, datamodule, args.k, args.chunk, args.seed, classifier)
    samples_file = args.out.parent / SAMPLES_FILE  # before the record, which marks the evaluation done
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(samples_file) as temporary:
        with open(temporary, "wb") as stream:
            np.savez(stream, **result.pop("samples"))
    words = ["python", "-m", "stochmotion.evaluation.positions", *(sys.argv[1:] if argv is None else argv)]
    record = recorded(
        {
            "method": predictor.name,
            **provenance,
            "source_sha256": datamodule.load_release().manifest["source_sha256"],
            **result,
            "samples_file": str(samples_file.resolve()),
            "wall_s": round(time.perf_counter() - started, 1),
        },
        shown_in(shlex.join(words)),
    )
    print(write_facts(record, args.out))
    for subset in SUBSETS:
        values = ", ".join(
            f"{name} {value:.4f}" for name, value in record["metrics"][subset].items() if value is not None
        )
        print(
            f"{subset} ({record['windows']['all'] if subset == 'all' else record['with_neighbours']} windows): {values}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
