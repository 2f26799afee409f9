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

from collections.abc import Sequence

from stochmotion.files import shown
from stochmotion.reports.discovery import Result

RECORD_KEY = "inception_classifier"  # in metrics.json
COLUMN = "inception_score"  # the column it scores


def identity(found: object) -> tuple | None:
    """(key, held-out accuracy, train accuracy, weights' sha256) of a recorded classifier
    (`ActionClassifier.identity()`, as metrics.json or a position record holds it), or None."""
    if not isinstance(found, dict):
        return None
    return found.get("key"), found.get("held_out_accuracy"), found.get("train_accuracy"), found.get("weights_sha256")


def same(a: tuple | None, b: tuple | None) -> bool:
    """Whether two recorded identities are one classifier: the same key and accuracies, and the
    same weights wherever both give them (records older than the weights' hash lack it)."""
    if a is None or b is None:
        return a is b
    return a[:3] == b[:3] and (a[3] is None or b[3] is None or a[3] == b[3])


def majority(identities: Sequence[tuple | None]) -> tuple | None:
    """The recorded identity that most others are `same` as (a tie goes to the first); None where
    none was recorded."""
    recorded = [found for found in identities if found is not None]
    if not recorded:
        return None
    return max(recorded, key=lambda found: sum(same(found, other) for other in recorded))


def classifier_of(result: Result) -> tuple | None:
    """The IS classifier an evaluation recorded, or None."""
    return identity((result.metrics or {}).get(RECORD_KEY))


def describe(identity: tuple | None) -> str:
    if identity is None:
        return "not recorded"
    key, held_out, _, sha = identity
    return f"key {key}, held-out accuracy {held_out}, weights {str(sha)[:12]}"


def reference_classifier(results: Sequence[Result], dataset: str, setting: str) -> tuple | None:
    """The classifier most of the dataset's evaluations of `setting` (and its baselines) recorded;
    None where none recorded one. A tie goes to the one recorded first in path order."""
    return majority(
        [
            classifier_of(r)
            for r in sorted(results, key=lambda r: str(r.path))
            if r.status == "ok" and r.dataset == dataset and (r.baseline or r.setting == setting)
        ]
    )


def same_classifier(usable: Sequence[Result], reference: tuple | None) -> tuple[list[Result], list[str]]:
    """(the results whose IS comes from `reference`, a note for each of the others)."""
    if reference is None:
        return list(usable), []
    kept, notes = [], []
    for r in usable:
        found = classifier_of(r)
        if same(found, reference):
            kept.append(r)
        else:
            notes.append(
                f"{r.method} / {r.dataset}: IS of `{shown(r.eval_dir / 'metrics.json')}` left out: its classifier "
                f"({describe(found)}) is not the one the table's other evaluations read ({describe(reference)})"
            )
    return kept, notes
