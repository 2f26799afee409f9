"""Labels beside scattered points (stochmotion.reports.labels): none covers another or a marker."""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from stochmotion.reports.labels import MARKER_RADIUS, OFFSETS, _overlap, place_labels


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


def test_a_label_with_no_free_place_goes_where_it_covers_least():
    points = [(1.0, 1.0, "a label long enough to cover the others")] * 6 + [(1.0, 1.0, "x")]
    figure, ax = axes_with(points)
    labels = place_labels(ax, points, fontsize=7)
    renderer = figure.canvas.get_renderer()
    assert len(labels) == 7
    last, others = labels[-1], [label.get_window_extent(renderer) for label in labels[:-1]]
    marker = ax.transData.transform([(1.0, 1.0)])[0]
    radius = MARKER_RADIUS * figure.dpi / 72
    obstacles = [*others, *[Bbox.from_extents(*(marker - radius), *(marker + radius))] * len(points)]

    def covered(offset) -> float:
        dx, dy, ha, va = offset
        trial = ax.annotate("x", (1.0, 1.0), (dx, dy), textcoords="offset points", ha=ha, va=va, fontsize=7)
        extent = trial.get_window_extent(renderer)
        trial.remove()
        return sum(_overlap(extent, box) for box in obstacles)

    chosen = next(offset for offset in OFFSETS if offset[:2] == last.xyann)
    assert covered(chosen) == min(covered(offset) for offset in OFFSETS)
