"""The running node graph as processes: start, supervise, monitor, analyse, plot."""
