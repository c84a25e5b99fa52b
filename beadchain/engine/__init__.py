"""How LAMMPS runs a scene: numerics (timestep, rate, budgets), inputs (the one place that
turns a scene into LAMMPS input), the drivers of each protocol (driver, dynamic, quasistatic),
the one run loop (runner), the shared approach path (approach), results and dumps."""
