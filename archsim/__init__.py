"""archsim: what the computer in the loop does to an adaptive robot controller.

Data flows one way: workload + algorithm + architecture -> schedule (Timing)
-> closed loop -> metrics -> tables and plots.  See docs/ and README.md.

From Python (docs/python.md)::

    import archsim
    run = archsim.simulate(speed_m_s=2.5, lag=3)
    run.to_pandas()                      # the row archsim sweep's table holds
    archsim.compare(["array_shared", "array_thesis"], speeds=[1.25, 4.25]).to_pandas()

The functions of :mod:`archsim.api` are loaded when first used (PEP 562), so the command line's
``archsim --help`` imports none of the numerics.
"""

from archsim.version import __version__

__all__ = ["config", "simulate", "schedule", "compare", "sweep", "recommend", "reproduce", "register",
           "Run", "Schedule", "Table", "Recommendation", "__version__"]


def __getattr__(name: str):
    if name in __all__:
        from archsim import api

        return getattr(api, name)
    raise AttributeError(f"module 'archsim' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
