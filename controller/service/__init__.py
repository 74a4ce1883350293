"""The thin shell around the pure core: time, the wire and the user's commands, nothing else."""
