"""The paper's experiment in simulation: run, statistics, claims, figures, markdown."""
