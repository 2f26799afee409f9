"""Evaluation infrastructure: the test protocol of a run (`protocol`, the entry; `predictors`, `conditions`,
`scoring`, `learned`, its pieces) and metrics over training (`curves`)."""
