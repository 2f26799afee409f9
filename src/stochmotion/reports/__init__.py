"""Tables and figures from finished runs (`python -m stochmotion.reports`), and the drivers that make
the runs: sweeps (`python -m stochmotion.reports.sweeps`), the CPU-scale reproduction
(`python -m stochmotion.reports.reproduce`) and Quality's sanity rows (`stochmotion.reports.sanity`).
"""
