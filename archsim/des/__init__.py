"""The discrete-event engine: a plan of resources and per-sample tasks (:mod:`~archsim.des.plan`), its SimPy
simulation (:mod:`~archsim.des.simulation`), the detection and extension of a schedule that repeats
(:mod:`~archsim.des.periodic`, :mod:`~archsim.des.records`), the result and its Timing
(:mod:`~archsim.des.result`), whether a machine keeps up (:mod:`~archsim.des.keepup`) and schedules cached by
content (:mod:`~archsim.des.cache`).  It knows no architecture: the kinds (:mod:`archsim.arch`) build plans.
"""
