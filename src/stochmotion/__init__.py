"""stochmotion: stochastic human motion prediction (Mix-and-Match and baselines).

The research core lies at the top of the package (conditioning, mixmatch, model, schedules,
geometry, skeleton, with baselines/ and metrics/); data/ reads and prepares the datasets;
training/, evaluation/, evaluators/, reports/ and drivers/ are the infrastructure around it.
"""

if __name__ != "stochmotion":  # `import src.stochmotion` from the checkout would be a second copy
    raise ImportError(f"import stochmotion, not {__name__} (install the checkout: make install)")

__version__ = "0.1.0"
