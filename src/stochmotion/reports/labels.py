"""Labels beside scattered points that do not cover each other (the APD-ADE figure's published rows)."""

from __future__ import annotations

from collections.abc import Sequence

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Annotation
from matplotlib.transforms import Bbox

# (dx, dy) in points from the point, and the text's alignment there: right above, right below,
# left above, left below, above, below. The first is where a label goes when the space is free.
OFFSETS = (
    (4, 3, "left", "bottom"),
    (4, -3, "left", "top"),
    (-4, 3, "right", "bottom"),
    (-4, -3, "right", "top"),
    (0, 6, "center", "bottom"),
    (0, -6, "center", "top"),
    (6, 0, "left", "center"),
    (-6, 0, "right", "center"),
)
MARKER_RADIUS = 3.5  # points: a label covers no marker (scatter's s=36 is a 6-point disc)


def place_labels(
    ax: Axes, points: Sequence[tuple[float, float, str]], avoid: Sequence[tuple[float, float]] = (), **text
) -> list[Annotation]:
    """Annotate each (x, y, label) at the first of OFFSETS where it covers no marker of `points` or
    `avoid` (other points drawn, unlabelled here) and no label placed before it (in the order of x,
    then y), or, when every place is taken, where it covers the least of them.

    Call it once the axes hold everything else, so that their limits are final. `text`: the
    annotations' text properties (fontsize, colour). Returns the annotations, in that order.
    """
    figure = ax.get_figure()
    assert isinstance(figure, Figure), "the axes belong to a figure of their own"
    canvas = figure.canvas if isinstance(figure.canvas, FigureCanvasAgg) else FigureCanvasAgg(figure)
    renderer = canvas.get_renderer()
    ax.autoscale_view()
    radius = MARKER_RADIUS * figure.dpi / 72  # points to pixels
    markers = [
        Bbox.from_extents(u - radius, v - radius, u + radius, v + radius)
        for u, v in ax.transData.transform([*((x, y) for x, y, _ in points), *avoid])
    ]
    placed: list[Annotation] = []
    for x, y, label in sorted(points, key=lambda point: (point[0], point[1])):
        boxes = markers + [other.get_window_extent(renderer) for other in placed]
        covered = []  # per offset, the area of markers and labels its text would cover
        for dx, dy, ha, va in OFFSETS:
            annotation = ax.annotate(label, (x, y), (dx, dy), textcoords="offset points", ha=ha, va=va, **text)
            extent = annotation.get_window_extent(renderer)
            annotation.remove()
            covered.append(sum(_overlap(extent, box) for box in boxes))
            if covered[-1] == 0:
                break
        dx, dy, ha, va = OFFSETS[covered.index(min(covered))]
        placed.append(ax.annotate(label, (x, y), (dx, dy), textcoords="offset points", ha=ha, va=va, **text))
    return placed


def _overlap(a: Bbox, b: Bbox) -> float:
    """The area two boxes share, in pixels (0 when apart)."""
    width = min(a.x1, b.x1) - max(a.x0, b.x0)
    height = min(a.y1, b.y1) - max(a.y0, b.y0)
    return max(width, 0.0) * max(height, 0.0)
