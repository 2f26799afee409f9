"""Labels beside scattered points (stochmotion.reports.labels): none covers another or a marker."""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from stochmotion.reports.labels import OFFSETS, place_labels


def axes_with(points, avoid=()):
    figure = Figure(figsize=(6, 4))
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    ax.scatter([x for x, *_ in points] + [x for x, _ in avoid], [y for _, y, *_ in points] + [y for _, y in avoid])
    return figure, ax


def test_labels_of_close_points_cover_neither_each_other_nor_a_marker():
    # GMVAE and Pose-Knows of DLow's table lie 0.05 m apart in APD and share their ADE
    points = [(6.7, 0.461, "GMVAE"), (6.75, 0.461, "Pose-Knows (Walker)"), (6.25, 0.448, "BoM"), (0.0, 0.9, "far")]
    avoid = [(6.72, 0.47)]
    figure, ax = axes_with(points, avoid)
    labels = place_labels(ax, points, avoid, fontsize=7)
    renderer = figure.canvas.get_renderer()
    boxes = [label.get_window_extent(renderer) for label in labels]
    assert [label.get_text() for label in labels] == ["far", "BoM", "GMVAE", "Pose-Knows (Walker)"]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
    for u, v in ax.transData.transform([(x, y) for x, y, _ in points] + avoid):
        assert not any(box.contains(u, v) for box in boxes)
    assert labels[0].xyann == OFFSETS[0][:2]  # a label with room goes where labels usually go


def test_a_label_with_no_free_place_takes_the_first():
    points = [(1.0, 1.0, "a label long enough to cover the others")] * 8
    _, ax = axes_with(points)
    labels = place_labels(ax, points, fontsize=7)
    assert len(labels) == 8 and labels[-1].xyann == OFFSETS[0][:2]
