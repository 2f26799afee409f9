"""The samples figure of the position protocol (stochmotion.reports.position_samples), on made-up npz files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from PIL import Image

from stochmotion.reports import position_samples as P

WINDOWS = ["S9/walking_1@1200", "S9/walking_1@1225", "S11/eating_2@0"]


def arrays(n: int = 3, k: int = 4, seed: int = 0, windows=WINDOWS) -> dict:
    rng = np.random.default_rng(seed)

    def poses(*shape: int) -> np.ndarray:
        return (0.3 * rng.standard_normal((*shape, 16, 3))).astype(np.float32)

    return {
        "observed": poses(n, 25),
        "truth": poses(n, 100),
        "samples": poses(n, k, 100),
        "windows": np.array(windows[:n]),
    }


def write(path: Path, **data) -> Path:
    np.savez(path, **data)
    return path


def test_read_samples_round_trips(tmp_path):
    data = arrays(k=5)
    read = P.read_samples(write(tmp_path / "position_samples.npz", **data))
    assert set(read) == set(P.ARRAYS)
    for name in ("observed", "truth", "samples"):
        assert read[name].dtype == np.float32
        np.testing.assert_array_equal(read[name], data[name])
    assert read["samples"].shape == (3, 5, 100, 16, 3)
    assert list(read["windows"]) == WINDOWS


@pytest.mark.parametrize(
    "change, message",
    [
        ({"truth": np.zeros((3, 99, 16, 3), np.float32)}, r"`truth` has shape \(3, 99, 16, 3\)"),
        ({"observed": np.zeros((2, 25, 16, 3), np.float32)}, "`observed` has shape"),
        ({"samples": np.zeros((3, 4, 100, 17, 3), np.float32)}, "`samples` has shape"),
        ({"samples": np.zeros((3, 100, 16, 3), np.float32)}, "`samples` has shape"),
    ],
)
def test_read_samples_names_the_file_when_shapes_disagree(tmp_path, change, message):
    path = write(tmp_path / "bad.npz", **{**arrays(), **change})
    with pytest.raises(ValueError, match=message) as error:
        P.read_samples(path)
    assert str(path) in str(error.value)


def test_read_samples_names_the_file_and_the_missing_array(tmp_path):
    data = arrays()
    del data["windows"]
    path = write(tmp_path / "no_windows.npz", **data)
    with pytest.raises(ValueError, match="missing array.*windows") as error:
        P.read_samples(path)
    assert str(path) in str(error.value)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not an npz")
    with pytest.raises(ValueError, match="garbage.npz"):
        P.read_samples(garbage)


def test_the_figure_is_written_for_one_shared_window(tmp_path, monkeypatch):
    first = write(tmp_path / "a.npz", **arrays(k=4, seed=1))
    second = write(tmp_path / "b.npz", **arrays(k=4, seed=2))
    figures = []
    original = P.save
    monkeypatch.setattr(P, "save", lambda fig, path: figures.append(fig) or original(fig, path))

    out = P.draw_position_samples(
        [("Ours", first), ("HumanMAC", second)], tmp_path / "figs" / "samples.png", n_samples=3
    )

    assert out == tmp_path / "figs" / "samples.png"
    assert out.stat().st_size > 5_000
    with Image.open(out) as image:
        pixels = np.asarray(image.convert("L"))
    assert image.width > image.height > 100
    assert (pixels < 40).sum() > 200  # the true poses are drawn in black

    (fig,) = figures
    title = fig._suptitle.get_text()
    assert "S9/walking_1@1200" in title and "3 samples of 4" in title
    axes = fig.axes
    assert [ax.get_ylabel().splitlines()[0] for ax in axes] == ["Ours", "HumanMAC"]
    for ax in axes:  # per frame: 3 samples and the truth, each one collection of 16 bones
        collections = [c for c in ax.collections if isinstance(c, LineCollection)]
        assert len(collections) == 3 * (3 + 1)
        assert all(len(c.get_segments()) == 16 for c in collections)
        assert len(ax.lines) == 5 * 16  # the faded observed poses
    # the truth drawn at +2.0 s is frame 100 of window 0, with its root at the origin
    truth = P.read_samples(first)["truth"][0, 99]
    drawn = np.asarray(axes[0].collections[-1].get_segments())  # (16, 2, 2): child then parent
    dx = drawn[0, 1, 0]  # bone 1's parent is the root, at x = 0 before the shift
    np.testing.assert_allclose(drawn[:, 0, 0] - dx, truth[:, 0], atol=1e-6)
    np.testing.assert_allclose(drawn[:, 0, 1], truth[:, 1], atol=1e-6)


def test_methods_with_different_sample_counts_say_so(tmp_path, monkeypatch):
    figures = []
    original = P.save
    monkeypatch.setattr(P, "save", lambda fig, path: figures.append(fig) or original(fig, path))
    one = write(tmp_path / "a.npz", **arrays(k=2))
    other = write(tmp_path / "b.npz", **arrays(k=6))
    P.draw_position_samples([("A", one), ("B", other)], tmp_path / "out.png", n_samples=5)
    assert "2 of 2, 5 of 6" in figures[0]._suptitle.get_text()
    assert [ax.get_ylabel().splitlines()[1] for ax in figures[0].axes] == ["2 of 2 samples", "5 of 6 samples"]


def test_a_file_with_other_windows_is_named(tmp_path):
    first = write(tmp_path / "a.npz", **arrays())
    reordered = write(tmp_path / "reordered.npz", **arrays(windows=[WINDOWS[1], WINDOWS[0], WINDOWS[2]]))
    with pytest.raises(ValueError, match="reordered.npz: its windows differ from those of .*a.npz"):
        P.draw_position_samples([("A", first), ("B", reordered)], tmp_path / "out.png")
    fewer = write(tmp_path / "fewer.npz", **arrays(n=2))
    with pytest.raises(ValueError, match=r"fewer.npz: its windows differ.*\(2 vs 3 windows"):
        P.draw_position_samples([("A", first), ("B", fewer)], tmp_path / "out.png")
    assert not (tmp_path / "out.png").exists()


def test_a_file_whose_shapes_disagree_is_named(tmp_path):
    first = write(tmp_path / "a.npz", **arrays())
    bad = write(tmp_path / "short_truth.npz", **{**arrays(), "truth": np.zeros((3, 50, 16, 3), np.float32)})
    with pytest.raises(ValueError, match="short_truth.npz: `truth` has shape"):
        P.draw_position_samples([("A", first), ("B", bad)], tmp_path / "out.png")
    assert not (tmp_path / "out.png").exists()
