"""What is simulated: the scene and its protocol (scene), the model's energy and constants
(energy, an independent statement of MODEL.md tested against LAMMPS forces), the chain's
linear theory (theory) and the outcome rule (outcome)."""
