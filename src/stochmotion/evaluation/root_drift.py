"""How much of a trained run's position-protocol error comes from its root's heading.

    python -m stochmotion.evaluation.root_drift --run RUN [--run RUN2 ...] --out FILE.json

A scheme trained on the release's root rotation (`data.root_rotation=increments`) predicts it
as a per-frame increment (the release's columns 3-5, SPEC 4.5), and the protocol's positions
integrate it over the 100 predicted frames (`stochmotion.data.positions.protocol_positions`),
so a small error in every increment turns the whole body further and further; one trained on
the root relative to the last observed frame (`relative`) predicts each frame's heading. This
diagnostic samples K futures for `--windows` test windows spread over the test set and gives,
per run: its root rotation, the mean angle of the predicted root's per-frame increments (rad a
frame; of a relative root, between consecutive frames) beside the true futures', and the
best-of-K ADE (SPEC 5, 48-vectors) with the predicted root and with the root held (the body
keeps the heading of its last observed frame: every increment, or every relative rotation, the
identity). It is not a row of the table: the held root is not the method's prediction.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from stochmotion import methods
from stochmotion.data import positions
from stochmotion.evaluation.positions import kept_windows, sample_positions
from stochmotion.evaluation.predictors import load_run
from stochmotion.files import write_text_atomically
from stochmotion.geometry import quat_conjugate, quat_multiply
from stochmotion.project import git_state, machine

IDENTITY = (1.0, 0.0, 0.0, 0.0)  # (w, x, y, z)


def increment_angle(quaternions: torch.Tensor) -> torch.Tensor:
    """(..., 4) unit quaternions (w first) -> (...) their rotation angles, radians."""
    return 2 * torch.acos(quaternions[..., 0].abs().clamp(max=1.0))


def root_increments(root: torch.Tensor, root_rotation: str) -> torch.Tensor:
    """(..., T, 4) a future's root rotations -> (..., T, 4) its per-frame increments: the
    rotations themselves, or of a root relative to the last observed frame (the identity before
    the first predicted frame) the rotation from each frame to the next."""
    if root_rotation == "increments":
        return root
    previous = torch.cat((torch.zeros_like(root[..., :1, :]), root[..., :-1, :]), dim=-2)
    previous[..., 0, 0] = 1.0
    return quat_multiply(root, quat_conjugate(previous))


def best_of_k_ade(pred: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """pred (b, K, T, 16, 3), truth (b, T, 16, 3) -> (b,) the best sample's mean 48-vector distance."""
    distances = torch.linalg.vector_norm((pred - truth[:, None]).flatten(-2), dim=-1)  # (b, K, T)
    return distances.mean(-1).amin(-1)


def root_drift(run: Path, n_windows: int, k: int, seed: int, cache_dir: str | None) -> dict:
    trained, datamodule, run_metrics, _ = load_run(run, None, None, "last")
    root = datamodule.root_rotation
    if cache_dir:
        datamodule.cache_dir = cache_dir
    release, windows = datamodule.load_release(), datamodule.test_windows()
    chosen = kept_windows(len(windows), n_windows)
    orientations = positions.last_observed_orientations(release, [windows[i] for i in chosen])
    futures = positions.window_positions(release, [windows[i] for i in chosen])[:, positions.N_OBSERVED :]
    test_set = datamodule.test_dataloader().dataset
    torch.manual_seed(seed)
    predicted, held, angles, true_angles = [], [], [], []
    for part in torch.arange(len(chosen)).split(16):
        items = [test_set[chosen[i]] for i in part.tolist()]
        observed = torch.stack([item["observed"] for item in items])
        with torch.no_grad():
            samples = trained.sample(observed, k, positions.N_PREDICTED)  # (b, K, 100, J, 4)
        true_future = torch.stack([item["future"] for item in items])
        angles.append(increment_angle(root_increments(samples[..., 0, :], root)).mean())
        true_angles.append(increment_angle(root_increments(true_future[..., 0, :], root)).mean())
        still = samples.clone()
        still[..., 0, :] = torch.tensor(IDENTITY, dtype=samples.dtype)
        truth = torch.from_numpy(futures[part.numpy()]).double()
        predicted.append(best_of_k_ade(sample_positions(samples, orientations[part], root), truth))
        held.append(best_of_k_ade(sample_positions(still, orientations[part], root), truth))
    return {
        "run": str(run),
        "method": trained.name,
        "label": methods.label(trained.name),
        "training_seed": run_metrics.get("seed"),
        "global_step": run_metrics.get("global_step"),
        "root_rotation": root,
        "windows": len(chosen),
        "k": k,
        "root_increment_rad_per_frame": {
            "predicted": float(torch.stack(angles).mean()),
            "true_futures": float(torch.stack(true_angles).mean()),
        },
        "ade": {
            "predicted_root": float(torch.cat(predicted).mean()),
            "root_held": float(torch.cat(held).mean()),
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.evaluation.root_drift", description=__doc__)
    parser.add_argument("--run", type=Path, action="append", required=True, help="a run of data=h36m_positions")
    parser.add_argument("--windows", type=int, default=64, help="test windows, spread over the test set")
    parser.add_argument("--k", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cache-dir", default=None, help="where the prepared release is cached")
    parser.add_argument("--out", type=Path, required=True, help="the JSON file to write")
    args = parser.parse_args(argv)
    command = "python -m stochmotion.evaluation.root_drift " + " ".join(sys.argv[1:] if argv is None else argv)
    record = {
        "command": command,
        "git": git_state(),
        "machine": machine(),
        "runs": [root_drift(run, args.windows, args.k, args.seed, args.cache_dir) for run in args.run],
    }
    write_text_atomically(args.out, json.dumps(record, indent=1) + "\n")
    for row in record["runs"]:
        print(
            f"{row['method']}: root increments {row['root_increment_rad_per_frame']['predicted']:.3f} rad/frame "
            f"(true {row['root_increment_rad_per_frame']['true_futures']:.3f}); best-of-{row['k']} ADE "
            f"{row['ade']['predicted_root']:.3f} with them, {row['ade']['root_held']:.3f} with the root held"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
