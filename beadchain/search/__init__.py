"""D* from runs: the multi-section search on an outcome function (bisect), its verification
and refinement on the case itself (convergence), the run cache (runcache) and find_dstar (dstar)."""
