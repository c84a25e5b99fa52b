"""Reading what the beams did: trajectories with MDAnalysis (trajectory) and figures (plots)."""
