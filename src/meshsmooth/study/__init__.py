"""The comparison protocol of the paper (Sec. 4): error curves over iterations, the optimal
iteration count τ of eq. (6), results at τ and 5τ, reports, reproduction of the paper's
findings, and sweeps over many meshes and settings."""
