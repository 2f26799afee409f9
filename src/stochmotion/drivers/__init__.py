"""The drivers that make the runs of the reports, each step a plain command printed before it runs.

- `python -m stochmotion.drivers.sweeps`: a sweep of sweeps/ (a Hydra multirun), its evaluations
  and its report;
- `python -m stochmotion.drivers.reproduce`: the resumable CPU-scale reproduction of every method
  on Human3.6M and CMU, with its record (`stochmotion.drivers.record`);
- `python -m stochmotion.drivers.sanity`: Quality's sanity rows on a dataset.

`stochmotion.drivers.commands` makes every train.py / evaluate.py / curves / report command line,
`stochmotion.drivers.steps` runs them. The reports themselves are `stochmotion.reports`.
"""
