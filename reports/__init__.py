"""Tables, plots and rerun recordings built from a sweep's results store."""
