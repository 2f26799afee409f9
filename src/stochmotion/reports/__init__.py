"""Tables and figures from finished runs (`python -m stochmotion.reports`, `stochmotion.reports.cli`).

One module per job: `discovery` finds the results below RUNS, `cells` makes a cell of them,
`tables` holds the specs of Tables 1-3, `literature` their published rows, `build` a table of one
setting, `render` its Markdown, LaTeX and CSV, `euler` the Euler listing, `figures` and `draw`
Figures 4-6, `claims` the paper's claims judged on the tables, `index` what was written, and
`archive` the runs' small files kept with a report. The drivers that make the runs are
`stochmotion.drivers`.
"""
