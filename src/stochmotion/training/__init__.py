"""Training infrastructure: one run (`run`), its callbacks and loggers, several processes (`distributed`)."""
