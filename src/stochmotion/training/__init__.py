"""Training infrastructure: one run (`run`), what its directory holds (`rundir`), resuming it
(`resume`), the checks before it starts (`guard`, `checks`), its callbacks and loggers, several
processes (`distributed`)."""
