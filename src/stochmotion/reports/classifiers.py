"""One classifier per column: the Inception Scores of a table come from one action classifier.

The IS classifier is trained once per release and cached (`stochmotion.evaluators.action`);
trained again, on another machine or another kind of CPU, it is another classifier, and its IS
values do not compare with the first one's. Since the evaluations record the classifier they
read (metrics.json's `inception_classifier`: cache key, accuracies, the weights' sha256), a
table's IS values of one dataset are those of the classifier most of its evaluations recorded
(`reference_classifier`); the others, and those that recorded none where another did, are left
out of the cell and named in its notes (`same_classifier`). Where no evaluation of the dataset
recorded one, every value is kept, as before the record existed.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from stochmotion.files import shown
from stochmotion.reports.discovery import Result

RECORD_KEY = "inception_classifier"  # in metrics.json
COLUMN = "inception_score"  # the column it scores


def classifier_of(result: Result) -> tuple | None:
    """(key, held-out accuracy, train accuracy, weights' sha256) of the recorded IS classifier, or None."""
    found = (result.metrics or {}).get(RECORD_KEY)
    if not isinstance(found, dict):
        return None
    return found.get("key"), found.get("held_out_accuracy"), found.get("train_accuracy"), found.get("weights_sha256")


def describe(identity: tuple | None) -> str:
    if identity is None:
        return "not recorded"
    key, held_out, _, sha = identity
    return f"key {key}, held-out accuracy {held_out}, weights {str(sha)[:12]}"


def reference_classifier(results: Sequence[Result], dataset: str, setting: str) -> tuple | None:
    """The classifier most of the dataset's evaluations of `setting` (and its baselines) recorded;
    None where none recorded one. A tie goes to the one recorded first in path order."""
    recorded = [
        classifier_of(r)
        for r in sorted(results, key=lambda r: str(r.path))
        if r.status == "ok" and r.dataset == dataset and (r.baseline or r.setting == setting)
    ]
    counts = Counter(identity for identity in recorded if identity is not None)
    return counts.most_common(1)[0][0] if counts else None


def same_classifier(usable: Sequence[Result], reference: tuple | None) -> tuple[list[Result], list[str]]:
    """(the results whose IS comes from `reference`, a note for each of the others)."""
    if reference is None:
        return list(usable), []
    kept, notes = [], []
    for r in usable:
        identity = classifier_of(r)
        if identity == reference:
            kept.append(r)
        else:
            notes.append(
                f"{r.method} / {r.dataset}: IS of `{shown(r.eval_dir / 'metrics.json')}` left out: its classifier "
                f"({describe(identity)}) is not the one the table's other evaluations read ({describe(reference)})"
            )
    return kept, notes
