"""The position protocol's table and figure (stochmotion.reports.positions) from records written here.

The records' metric values are made up; the means and 95 % intervals of our rows are recomputed
below with scipy's own `t.interval`, and the published rows are checked against
../shared/literature/position_protocol_published.csv, which reports/literature.csv copies.
"""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path

import pytest
from scipy import stats

from stochmotion.data.root_rotation import representation as representation_name
from stochmotion.files import shown
from stochmotion.reports import position_records, position_summary, positions
from stochmotion.reports.literature import read_literature
from stochmotion.reports.render import latex_escape
from stochmotion.training.rundir import POSITIONS_FILE

ROOT = Path(__file__).resolve().parents[1]
LITERATURE = ROOT / "reports" / "literature.csv"
PUBLISHED = ROOT / ".." / "shared" / "literature" / "position_protocol_published.csv"
MACHINE = {"cpu": "Fixture CPU 9000", "cpu_count": 2, "torch": "2.13.0+cpu"}
FK = representation_name("quaternions", "relative")  # the protocol's default
# Made-up metrics (metres; CMD and FID in their own units) per training seed.
WALKER = {
    0: {"apd": 6.10, "ade": 0.480, "fde": 0.600, "mmade": 0.530, "mmfde": 0.610, "cmd": 9.1, "fid": 1.20},
    1: {"apd": 6.50, "ade": 0.470, "fde": 0.590, "mmade": 0.540, "mmfde": 0.620, "cmd": 8.7, "fid": 1.10},
    2: {"apd": 6.35, "ade": 0.495, "fde": 0.580, "mmade": 0.525, "mmfde": 0.605, "cmd": 8.9, "fid": 1.35},
}
YAN = {
    0: {"apd": 0.90, "ade": 0.520, "fde": 0.700, "mmade": 0.720, "mmfde": 0.880, "cmd": 12.0},
    1: {"apd": 1.10, "ade": 0.540, "fde": 0.690, "mmade": 0.730, "mmfde": 0.870, "cmd": 11.0},
}
ZERO = {"apd": 0.0, "ade": 0.600, "fde": 0.800, "mmade": 0.700, "mmfde": 0.850, "cmd": None}  # no FID


def record(method: str, seed: int | None, values: dict, representation: str = FK) -> dict:
    return {
        "command": f"python -m stochmotion.evaluation.positions --method {method} --seed-of-run {seed}",
        "commit": "abc1234",
        "machine": MACHINE,
        "method": method,
        "representation": representation,
        "training_seed": seed,
        "k": 50,
        "windows": {"S9": 2263, "S11": 1982, "all": 4245},
        "with_neighbours": 4197,
        "alone": 48,
        "metrics": {
            "all": values,
            "with_neighbours": {m: v + 0.01 if isinstance(v, float) else v for m, v in values.items()},
        },
    }


def write(folder: Path, name: str, content: dict | str) -> Path:
    """A record as the archive keeps it: `folder/<name>/position_protocol.json`."""
    path = folder / Path(name).stem / POSITIONS_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


@pytest.fixture
def records(tmp_path) -> Path:
    folder = tmp_path / "records"
    for seed, values in WALKER.items():
        write(folder, f"walker_seed{seed}.json", record("walker", seed, values))
    write(folder, "walker_positions_seed0.json", record("walker", 0, WALKER[0] | {"apd": 7.0}, "positions"))
    for seed, values in YAN.items():
        write(folder, f"yan_seed{seed}.json", record("yan", seed, values))
    write(folder, "zero_velocity.json", record("zero_velocity", None, ZERO))
    return folder


def made(records: Path, tmp_path: Path) -> tuple[list[dict], str, str]:
    """(table.csv's rows, table.md, table.tex) that the command line writes from `records`."""
    out = tmp_path / "out"
    assert positions.main(["--records", str(records), "--out", str(out), "--literature", str(LITERATURE)]) == 0
    with open(out / "table.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    return rows, (out / "table.md").read_text(), (out / "table.tex").read_text()


def expected(values: list[float]) -> tuple[float, float | None, float | None]:
    """(mean, low, high): the 95 % Student-t interval of the mean over seeds, as scipy computes it."""
    mean = statistics.fmean(values)
    if len(values) < 2:
        return mean, None, None
    sem = statistics.stdev(values) / len(values) ** 0.5
    low, high = stats.t.interval(0.95, len(values) - 1, loc=mean, scale=sem)
    return mean, low, high


def ours(rows: list[dict], method: str, representation: str = FK) -> dict:
    [row] = [
        r for r in rows if r["source"] == "computed" and (r["method"], r["representation"]) == (method, representation)
    ]
    return row


def markdown_row(markdown: str, label: str, representation: str | None = None) -> dict[str, str]:
    """{column header: cell text} of the Markdown table row of method `label` (and `representation`)."""
    lines = markdown.splitlines()
    header = next(line for line in lines if line.startswith("| method |")).strip("| ").split(" | ")
    start = f"| {label} | {representation} |" if representation else f"| {label} |"
    [row] = [line for line in lines if line.startswith(start)]
    return dict(zip(header, (cell.strip() for cell in row.strip()[1:-1].split("|"))))


def number(text: str) -> float | None:
    return float(text) if text else None


def test_our_rows_are_the_mean_and_95_percent_interval_over_training_seeds(records, tmp_path):
    rows, markdown, _ = made(records, tmp_path)
    for method, representation, seeds in (
        ("walker", FK, WALKER),
        ("yan", FK, YAN),
        ("walker", "positions", {0: WALKER[0] | {"apd": 7.0}}),
        ("zero_velocity", FK, {None: ZERO}),
    ):
        row = ours(rows, method, representation)
        assert row["n"] == str(len(seeds)) and row["seeds"] == ";".join(map(str, seeds))
        for metric in positions.METRICS:
            values = [v[metric] for v in seeds.values() if v.get(metric) is not None]
            if not values:
                assert row[f"all/{metric}"] == "" and row[f"all/{metric}/status"] == "missing", (method, metric)
                continue
            mean, low, high = expected(values)
            assert float(row[f"all/{metric}"]) == pytest.approx(mean), (method, metric)
            assert number(row[f"all/{metric}/low"]) == pytest.approx(low), (method, metric)
            assert number(row[f"all/{metric}/high"]) == pytest.approx(high), (method, metric)
            assert int(row[f"all/{metric}/n"]) == len(values)
            neighbours = expected([v + 0.01 for v in values])[0]
            assert float(row[f"with_neighbours/{metric}"]) == pytest.approx(neighbours)
    walker = markdown_row(markdown, "Walker et al. (per-step noise)", FK)
    mean, low, high = expected([v["apd"] for v in WALKER.values()])
    assert walker["APD"] == f"{mean:.3f} ± {high - mean:.3f}" and walker["n (seeds)"] == "3 (0, 1, 2)"
    zero = markdown_row(markdown, "Zero-velocity")
    assert zero["FID"] == zero["CMD"] == "—" and zero["ADE"] == "0.600" and zero["n (seeds)"] == "1 (untrained)"
    assert markdown_row(markdown, "Yan et al. (concatenation)")["FID"] == "—"


def test_every_published_number_is_shown_with_its_source_and_status(records, tmp_path):
    rows, markdown, latex = made(records, tmp_path)
    literature, problems = read_literature(LITERATURE)
    published = [e for e in literature if e["table"] == "positions" and e["method"]]
    assert not problems and len(published) >= 60
    lines = markdown.splitlines()
    statuses = {int(line.split(".", 1)[0]): line.split(". ", 1)[1] for line in lines if line[:1].isdigit()}
    for entry in published:
        [row] = [r for r in rows if r["source"] == "reported" and r["method"] == entry["method"]]
        assert (
            float(row[f"all/{entry['metric']}"]) == entry["value"]
            and row[f"all/{entry['metric']}/status"] == "reported"
        )
        assert entry["note"] in row["notes"] and entry["citation"] in row["sources"]
        assert entry["source_table"] in row["sources"]
        text = markdown_row(markdown, f"{entry['method']} (published)")[entry["metric"].upper()]
        value, mark = text.split(" [")
        assert float(value) == entry["value"] and statuses[int(mark.rstrip("]"))] == entry["note"], text
    assert "not yet checked in the paper" in latex and r"Yuan \& Kitani, DLow, ECCV 2020" in latex


def test_dlow_s_names_of_our_baselines_are_shown_both_ways(records, tmp_path):
    rows, markdown, latex = made(records, tmp_path)
    for dlow, method in (("Pose-Knows (Walker)", "walker"), ("MT-VAE (Yan)", "yan"), ("HP-GAN (Barsoum)", "barsoum")):
        assert [r["same_as"] for r in rows if r["method"] == dlow] == [method]
        label = {"walker": "Walker et al. (per-step noise)", "yan": "Yan et al.", "barsoum": "Barsoum et al."}[method]
        assert markdown_row(markdown, f"{dlow} (published)")["same method as"].startswith(f"ours: {label}")
    assert (
        markdown_row(markdown, "Walker et al. (per-step noise)", FK)["same method as"] == "DLow's Pose-Knows (Walker)"
    )
    assert "Pose-Knows = Walker et al., MT-VAE = Yan et al., HP-GAN = Barsoum et al." in markdown
    assert "Pose-Knows = Walker et al." in latex


def test_the_outputs_name_their_command_the_records_machines_and_what_differs(records, tmp_path):
    rows, markdown, latex = made(records, tmp_path)
    command = f"python -m stochmotion.reports.positions --records {records} --out {tmp_path / 'out'}"
    assert command in markdown and latex_escape(command) in latex
    assert {r["command"] for r in rows} == {f"{command} --literature {shown(LITERATURE)}"}
    assert "Fixture CPU 9000 (2 cores)" in markdown and "Fixture CPU 9000" in latex
    assert "python -m stochmotion.evaluation.positions --method walker --seed-of-run 2" in markdown
    assert "4245 test windows (S9 2263, S11 1982) of the complete release's 5168, 923 fewer" in markdown
    assert "forward kinematics on one skeleton" in markdown and "D3 positions" in markdown
    assert "K: 50 samples per window" in markdown and "not comparable with BeLFusion's" in markdown
    figure = tmp_path / "out" / "fig_apd_ade.png"
    assert figure.stat().st_size > 1000 and figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_malformed_record_is_named_and_no_record_is_an_error(tmp_path, capsys):
    bad = tmp_path / "bad"
    write(bad, "a_good.json", record("walker", 0, WALKER[0]))
    broken = write(bad, "broken.json", "{not json")
    with pytest.raises(position_records.RecordError, match=str(broken)):
        position_records.read_records(bad)
    assert positions.main(["--records", str(bad), "--out", str(tmp_path / "out")]) == 1
    assert str(broken) in capsys.readouterr().err
    broken.unlink()
    wrong = write(bad, "wrong.json", record("walker", 1, WALKER[1] | {"ade": "small"}))
    with pytest.raises(position_records.RecordError, match=rf"{wrong}.*metrics\.all\.ade"):
        position_records.read_records(bad)
    wrong.unlink()
    write(bad, "twice.json", record("walker", 0, WALKER[1]))
    with pytest.raises(position_records.RecordError, match=f"a_good/{POSITIONS_FILE}.*twice/{POSITIONS_FILE}"):
        positions.our_rows(position_records.read_records(bad))
    empty = tmp_path / "empty"
    empty.mkdir()
    assert positions.main(["--records", str(empty), "--out", str(tmp_path / "out")]) == 1
    assert f"no record ({POSITIONS_FILE}) below {empty}" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_literature_file_copies_every_published_row_of_the_position_protocol():
    if not PUBLISHED.is_file():
        pytest.skip(f"{PUBLISHED} is absent: the published numbers are not in this checkout")
    with open(PUBLISHED, newline="") as stream:
        shared = list(csv.DictReader(stream))
    assert {r["protocol"] for r in shared} == {"h36m_positions_50hz_25_100"} and {r["k"] for r in shared} == {"50"}
    with open(LITERATURE, newline="") as stream:
        ours = [
            r for r in csv.DictReader(line for line in stream if not line.startswith("#")) if r["table"] == "positions"
        ]
    copied = [r for r in ours if r["method"]]
    assert [(r["dataset"], r["action"]) for r in copied] == [("h36m_positions", "")] * len(shared)
    as_copied = [(r["method"], r["metric"], r["value"], r["citation"], r["source_table"], r["note"]) for r in copied]
    assert as_copied == [
        (r["method"], r["metric"].lower(), r["value"], r["source"], r["table"], r["status"]) for r in shared
    ]
    [note] = [r for r in ours if not r["method"]]  # the protocol and K of every number
    assert "h36m_positions_50hz_25_100" in note["note"] and "K = 50" in note["note"]


def test_an_fid_from_another_classifier_is_left_out_and_named(tmp_path):
    folder = tmp_path / "records"
    shared = {"key": "k1", "held_out_accuracy": 0.41, "train_accuracy": 0.68}
    for seed, values in WALKER.items():
        classifier = shared if seed < 2 else shared | {"held_out_accuracy": 0.45}  # trained again elsewhere
        write(folder, f"walker_seed{seed}.json", record("walker", seed, values) | {"fid_classifier": classifier})
    weighed = shared | {"weights_sha256": "aa"}  # the same classifier, its weights' hash recorded
    write(folder, "zero_velocity.json", record("zero_velocity", None, WALKER[0]) | {"fid_classifier": weighed})
    rows, markdown, _ = made(folder, tmp_path)
    walker = ours(rows, "walker")
    assert float(walker["all/fid"]) == pytest.approx(expected([WALKER[0]["fid"], WALKER[1]["fid"]])[0])
    assert walker["all/fid/n"] == "2" and float(walker["all/ade"]) == pytest.approx(
        expected([v["ade"] for v in WALKER.values()])[0]
    )
    assert "FID left out of" in markdown and "walker_seed2" in markdown.split("FID left out of")[1].split("\n")[0]
    assert "zero_velocity" not in markdown.split("FID left out of")[1].split("\n")[0]


def test_a_record_naming_no_fid_classifier_is_set_apart_only_where_others_name_one():
    from stochmotion.reports.position_records import other_classifiers

    named = {"key": "k1", "held_out_accuracy": 0.41, "train_accuracy": 0.68}
    with_classifier = [record("walker", seed, WALKER[seed]) | {"fid_classifier": named} for seed in (0, 1)]
    unnamed = record("walker", 2, WALKER[2])
    assert other_classifiers([unnamed, *with_classifier]) == [unnamed]
    assert other_classifiers([unnamed, record("yan", 0, YAN[0])]) == []  # none names one: all stand together


def test_position_summary_json_gives_documents_the_table_s_means_and_the_claims_intervals(records, tmp_path):
    rows, _, _ = made(records, tmp_path)
    summary = json.loads((tmp_path / "out" / "position_summary.json").read_text())
    names = {FK: "root relative", "positions": "positions"}
    computed = [r for r in rows if r["source"] == "computed"]
    assert sum(len(methods) for methods in summary["rows"].values()) == len(computed)
    for row in computed:
        entry = summary["rows"][names[row["representation"]]][row["method"]]
        assert entry["n"] == int(row["n"]) and ";".join(map(str, entry["seeds"])) == row["seeds"]
        for subset in ("all", "with_neighbours"):
            for metric in positions.METRICS:
                cell, key = entry[subset][metric], f"{subset}/{metric}"
                assert cell["mean"] == (number(row[key]) and pytest.approx(number(row[key]))), key
                assert cell["low"] == (number(row[f"{key}/low"]) and pytest.approx(number(row[f"{key}/low"])))
                assert cell["n"] == int(row[f"{key}/n"] or 0)
    with open(tmp_path / "out" / "claims.csv", newline="") as stream:
        claims = list(csv.DictReader(stream))
    assert claims and sum(len(groups) for groups in summary["verdicts"].values()) == len(claims)
    for claim in claims:
        verdict = summary["verdicts"][claim["id"]][claim["group"]]
        assert verdict["verdict"] == claim["verdict"] and verdict["text"] == claim["text"]
        assert verdict["better"]["n"] == int(claim["n_better"]) and verdict["worse"]["n"] == int(claim["n_worse"])
        assert verdict["low"] == (number(claim["low"]) and pytest.approx(number(claim["low"])))


def test_the_samples_figure_is_kept_where_the_samples_of_one_of_its_rows_are_gone(tmp_path, capsys):
    from test_position_samples import arrays
    from test_position_samples import write as write_samples

    walker, yan, later = (
        record(m, seed, values) | {"path": tmp_path / f"{m}{seed}" / POSITIONS_FILE}
        for m, seed, values in (("walker", 0, WALKER[0]), ("yan", 0, YAN[0]), ("yan", 1, YAN[1]))
    )
    walker["samples_file"] = str(write_samples(tmp_path / "walker.npz", **arrays(seed=1)))
    yan["samples_file"] = str(tmp_path / "gone" / "yan.npz")  # its run's folder did not outlive its machine
    later["samples_file"] = str(write_samples(tmp_path / "yan1.npz", **arrays(seed=2)))
    entries, missing = position_records.samples_entries([walker, yan, later])
    assert [name for name, _ in entries] == ["Walker et al."] and missing == ["Yan et al."]  # its seed 0, not 1
    out, literature = tmp_path / "out", read_literature(LITERATURE)[0]
    figure = out / positions.SAMPLES_FIGURE
    assert figure in positions.write_outputs([walker, yan, later], literature, out, "cmd")  # none yet: drawn
    drawn = figure.read_bytes()
    (tmp_path / "gone").mkdir()
    write_samples(tmp_path / "gone" / "yan.npz", **arrays(seed=3))
    assert figure in positions.write_outputs([walker, yan], literature, out, "cmd")  # every row's: redrawn
    full = figure.read_bytes()
    assert full != drawn
    (tmp_path / "gone" / "yan.npz").unlink()
    assert figure not in positions.write_outputs([walker, yan], literature, out, "cmd")
    assert figure.read_bytes() == full and "kept: no samples here of Yan et al." in capsys.readouterr().err


def test_the_committed_position_summary_is_what_its_archived_records_give(tmp_path):
    committed = ROOT / "reports" / "position_protocol"
    records = position_records.read_records(committed / "runs")
    positions.write_outputs(records, read_literature(LITERATURE)[0], tmp_path, "cmd")
    made = json.loads((tmp_path / position_summary.SUMMARY_JSON).read_text())
    kept = json.loads((committed / position_summary.SUMMARY_JSON).read_text())
    assert made["rows"] == kept["rows"] and made["verdicts"] == kept["verdicts"]
    assert kept["command"].startswith(
        "python -m stochmotion.reports.positions --records reports/position_protocol/runs"
    )
