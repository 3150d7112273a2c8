"""Running many closed loops: a run's job and its key (:mod:`~archsim.runner.jobs`), the result store
(:mod:`~archsim.runner.store`, :mod:`~archsim.runner.rows`, :mod:`~archsim.runner.compaction`), the serial or
Dask executor (:mod:`~archsim.runner.distributed`), the fingerprint of the code a row depends on
(:mod:`~archsim.runner.codehash`) and ensembles of nearby starts (:mod:`~archsim.runner.ensemble`).  It knows
no study: the studies (:mod:`archsim.experiments`) choose the runs.
"""
