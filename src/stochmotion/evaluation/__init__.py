"""Evaluation infrastructure: the test protocol of a run (`protocol`, the entry; `predictors`, `conditions`,
`scoring`, `learned`, its pieces), the Human3.6M position protocol's metrics over all its test
windows (`positions`) and metrics over training (`curves`)."""
