"""Evaluation infrastructure: the test protocol of a run (`protocol`), metrics over training (`curves`)."""
