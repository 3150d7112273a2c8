"""archsim: what the computer in the loop does to an adaptive robot controller.

Data flows one way: workload + algorithm + architecture -> schedule (Timing)
-> closed loop -> metrics -> tables and plots.  See docs/ and README.md.
"""

__version__ = "0.1.0"
