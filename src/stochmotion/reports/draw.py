"""The figures of a report (`stochmotion.reports.figures` draws them): which result Fig. 4 and the GIF
show, and Figures 5-6 from every result with curves, each figure written, or its placeholder, into OUT."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from stochmotion import methods
from stochmotion.files import shown
from stochmotion.reports import figures as F
from stochmotion.reports.discovery import Result

SAMPLE_FIGURES = ("fig4_samples.png", "samples.gif")  # drawn from one run's samples
FIGURE_FILES = (*SAMPLE_FIGURES, "fig5_latent_diversity.png", "fig6_diversity_quality.png")


def preference(result: Result) -> tuple:
    """The order in which results are shown in Fig. 4 and the GIF (lowest first): a method of conf/
    with fig4 (Mix-and-Match), on Human3.6M, a trained scheme, then by setting and seed."""
    featured, trained = methods.drawn_in("fig4"), methods.schemes()
    return (
        result.method not in featured,
        result.dataset != "h36m",
        result.method not in trained,
        result.setting,
        result.seed or 0,
    )


def pick_samples(results: Sequence[Result], path: Path | None, with_samples_only: bool = True) -> Result | None:
    """The result Fig. 4 and the GIF show: `path` if given, else the first by `preference`; among
    the results whose samples.npz is here, or (`with_samples_only=False`) among all of them."""
    with_samples = [r for r in results if (r.samples is not None or not with_samples_only) and r.method and r.dataset]
    if path is not None:
        return next((r for r in with_samples if r.path.resolve() == path.resolve()), None)
    return min(with_samples, key=preference, default=None)


def draw_figures(
    results: Sequence[Result], out: Path, samples_run: Path | None, condition: int | None
) -> tuple[list[Path], list[str]]:
    paths, problems = [], []
    chosen = pick_samples(results, samples_run)
    preferred = pick_samples(results, samples_run, with_samples_only=False)
    drawn_before = samples_run is None and (out / SAMPLE_FIGURES[0]).is_file()
    if drawn_before and preferred is not None and (chosen is None or preference(chosen) != preference(preferred)):
        # The run the figures show has no samples here (archived only: samples hold poses and
        # are never archived): the figures drawn from it stay, not replaced by another run's.
        problems.append(
            "fig4 and samples.gif kept as they were: no samples here of "
            f"`{shown(preferred.path)}`, the run they would show"
        )
        paths += [out / name for name in SAMPLE_FIGURES if (out / name).is_file()]  # still the report's
        chosen = None
    elif chosen is None:
        reason = (
            f"no evaluated run at {samples_run}" if samples_run else "no evaluated result with a samples.npz was found"
        )
        paths += [F.placeholder(out / "fig4_samples.png", "Fig. 4: samples of one condition", [reason])]
        problems.append(f"fig4 and samples.gif: {reason}")
    else:
        samples, dataset, method = chosen.samples, chosen.dataset, chosen.method
        assert samples is not None and dataset and method, "pick_samples picks a result with all three"
        for draw, name, title in (
            (F.fig4_samples, "fig4_samples.png", "Fig. 4: samples of one condition"),
            (F.samples_gif, "samples.gif", None),
        ):
            try:
                paths.append(draw(samples, dataset, method, out / name, condition))
            except (OSError, ValueError, KeyError) as error:  # a damaged samples.npz or a bad --condition
                reason = f"{name}: cannot draw `{chosen.samples}`: {type(error).__name__}: {error}"
                problems.append(reason)
                if title:
                    paths.append(F.placeholder(out / name, title, [reason]))
    curves = [
        F.Curve(r.method, r.dataset, r.seed, r.curves)
        for r in results
        if r.curves is not None and r.method and r.dataset and r.status in ("ok", "not evaluated")
    ]
    for plot, name in (
        (F.fig5_latent_diversity, "fig5_latent_diversity.png"),
        (F.fig6_diversity_quality, "fig6_diversity_quality.png"),
    ):
        path, missing, drawn = plot(curves, out / name)
        paths.append(path)
        if drawn:
            problems.append(f"{name.split('_')[0]} draws {', '.join(methods.label(m) for m in drawn)}")
        problems += missing
    if chosen is not None:
        problems.insert(0, f"fig4 and samples.gif show `{shown(chosen.path)}` ({chosen.method} on {chosen.dataset})")
    return paths, problems
