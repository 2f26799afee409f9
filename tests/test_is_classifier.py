"""Table 1's Inception Scores come from one action classifier (stochmotion.reports.classifiers)."""

from __future__ import annotations

import torch
from report_runs import fake_run

from stochmotion.evaluators.action import ActionClassifier, ActionClassifierConfig
from stochmotion.reports.build import build_table
from stochmotion.reports.discovery import collect
from stochmotion.reports.tables import table1_spec


def classifier(key: str, accuracy: float) -> dict:
    return {"key": key, "seed": 0, "held_out_accuracy": accuracy, "train_accuracy": 0.7, "weights_sha256": key * 8}


A, B = classifier("aaaa", 0.55), classifier("bbbb", 0.45)


def table(runs):
    return build_table(table1_spec(), collect(runs), "cpu_small", [])


def cell(built, method: str):
    row = next(r for r in built.rows if r.key == method)
    return row.cells[("h36m", "inception_score")]


def test_an_is_from_another_classifier_is_left_out_and_named(tmp_path):
    for seed, score, used in ((0, 2.0, A), (1, 3.0, A), (2, 9.0, B)):
        is_ = {"mean": score, "std": 0.1}
        fake_run(tmp_path, f"yan-{seed}", "yan", "h36m", seed, inception_score=is_, inception_classifier=used)
    fake_run(tmp_path, "mixmatch-0", "mixmatch", "h36m", 0, inception_score={"mean": 5.0, "std": 0.1})
    built = table(tmp_path)
    yan = cell(built, "yan")
    assert (yan.mean, yan.n, yan.seeds) == (2.5, 2, [0, 1])  # seed 2's classifier is B
    assert any("yan-2/eval/metrics.json` left out: its classifier (key bbbb" in note for note in yan.notes)
    # An evaluation that recorded no classifier cannot be shown to share A's: left out too.
    mixmatch = cell(built, "mixmatch")
    assert mixmatch.status == "unavailable" and mixmatch.mean is None
    assert "(not recorded) is not the one the table's other evaluations read (key aaaa" in mixmatch.notes[0]
    # The other columns keep every seed.
    row = next(r for r in built.rows if r.key == "yan")
    assert row.cells[("h36m", "diversity")].n == 3


def test_where_no_evaluation_recorded_its_classifier_every_is_is_kept(tmp_path):
    for seed in (0, 1):
        fake_run(tmp_path, f"yan-{seed}", "yan", "h36m", seed, inception_score={"mean": 2.0 + seed, "std": 0.1})
    yan = cell(table(tmp_path), "yan")
    assert (yan.mean, yan.n) == (2.5, 2) and not yan.notes


def test_a_classifier_names_itself_with_its_weights(tmp_path):
    config = ActionClassifierConfig(n_frames=8, channels=(4, 4, 4, 4, 4, 8), hidden=8, epochs=1)
    model = ActionClassifier(config, ("a", "b"), 3, metadata={"key": "k1", "held_out_accuracy": 0.5})
    model.save_weights(tmp_path / "model.pt")
    model.metadata["directory"] = str(tmp_path)
    first = model.identity()
    assert first["key"] == "k1" and first["held_out_accuracy"] == 0.5 and len(first["weights_sha256"]) == 64
    with torch.no_grad():
        next(model.network.parameters()).add_(1.0)
    model.save_weights(tmp_path / "model.pt")
    assert model.identity()["weights_sha256"] != first["weights_sha256"]


def test_one_classifier_is_one_key_accuracies_and_weights_and_the_majority_wins_ties_first():
    from stochmotion.reports.classifiers import identity, majority, same

    a, b, a_unhashed = identity(A), identity(B), identity({**A, "weights_sha256": None})
    a_retrained = identity({**A, "weights_sha256": "c" * 32})
    assert same(a, a_unhashed) and same(a_unhashed, a)  # a record older than the hash is read as A
    assert not same(a, a_retrained) and not same(a, b)
    assert not same(a, None) and same(None, None) and identity("not a record") is None
    assert majority([b, None, a, a_unhashed]) == a  # A twice (the unhashed copy counts), B once
    assert majority([b, a]) == b and majority([None, None]) is None
