"""Studies: batched simulation campaigns that return typed results (rendered by ``analysis/``).

==================  ======================================================================
module              what it computes
==================  ======================================================================
``sweep``           the helix sweep: one configuration flown over helix speeds, batched;
                    breaking points
``executors``       where batches run: this process (all cores) or a Dask cluster
``paper``           the paper's experiment (every configuration of its Table "Used poles")
``claims``          the paper's claims checked against a run of its experiment
``poles``           pole grids (natural frequency x damping ratio) x the helix sweep
``cascade``         the paper's cascade hypothesis: complex vs real attitude poles at
                    matched bandwidth
``saturation``      the breaking point against s_max, allocation and rotor kind
``validation``      flatctl's plant against MuJoCo
``robustness``      the paper's claims with motor lag, delay, noise, wind and model error, at
                    matched closed-loop bandwidth (paper's vehicle, Crazyflie)
``crosscheck``      flatctl's rotor-level plant against RotorPy's Multirotor (the rotorpy extra)
==================  ======================================================================

Import the study module you need (``from flatctl.studies import saturation``).
"""
