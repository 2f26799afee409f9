"""Conditioning baselines compared against Mix-and-Match, and the zero-velocity baseline."""

if __name__ != "stochmotion.baselines":  # `import baselines` from the checkout would be a second copy
    raise ImportError(f"import stochmotion.baselines, not {__name__} (src/stochmotion/baselines is this folder)")
