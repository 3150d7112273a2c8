"""The shipped search spaces of ``archsim recommend``, as TOML text (docs/recommend.md).

They live here rather than under ``workloads/`` because every TOML file there
is checked as a robot, trajectory, architecture or experiment
(``archsim check``); ``archsim recommend --show-space [--space NAME]`` prints
one, to copy and edit.
"""

from __future__ import annotations

#: The default space (docs/recommend.md gives the reason for each family and value): the adaptive
#: controllers the thesis builds its machines for, on every kind that can host them.
DEFAULT_SPACE = '''\
# The default search space of archsim recommend (docs/recommend.md): adaptive computed torque (ACTC) with
# the thesis's RLS or archsim's default identifier, on every architecture kind that can host it, at the
# thesis's unit of computation (25 us, Sect. 5.3.1) and on processors 2, 3.125 and 4 times faster.
# A key given a list is a dimension; the family is the product of its dimensions and algorithms.
name = "default"
source = "archsim docs/recommend.md"

# One CPU for everything, or the identifier and the control law on one each (Sect. 5.3, 5.3.1).
[[family]]
arch = "uniprocessor"
control_cpu = ["shared", "separate"]
controller_theta = "newest"
unit_us = [25.0, 12.5, 8.0, 6.25]
algorithm = ["actc/thesis", "actc/kalman"]

# The SIMD array (Sect. 5.3.1): the controller waits for Theta(k) (fresh) or takes Theta(k-1) (newest) ...
[[family]]
arch = "array"
pes = [2, 4, 6]
controller_theta = ["fresh", "newest"]
unit_us = [25.0, 12.5, 8.0, 6.25]
algorithm = ["actc/thesis", "actc/kalman"]

# ... and, waiting for Theta(k), the law that compensates the control delay the wait costs.
[[family]]
arch = "array"
pes = [2, 4, 6]
controller_theta = "fresh"
unit_us = [25.0, 12.5, 8.0, 6.25]
algorithm = ["actc-predict/kalman"]

# The pipeline in the thesis's layout (Sect. 5.3.2), steps 2 and 7 on 1, 2 or 3 processors each:
# the thesis's RLS as written and lag-compensated ...
[[family]]
arch = "pipeline"
split = [[1, 1], [2, 2], [3, 3]]
unit_us = [25.0, 12.5, 8.0, 6.25]
algorithm = ["actc/thesis"]
lag_mode = ["literal", "compensated"]

# ... and the default identifier, which takes a lag only compensated (docs/algorithms.md, Lag modes).
[[family]]
arch = "pipeline"
split = [[1, 1], [2, 2], [3, 3]]
unit_us = [25.0, 12.5, 8.0, 6.25]
algorithm = ["actc/kalman", "actc-predict/kalman"]
lag_mode = ["compensated"]

# The reduced-rate identifier (end of Sect. 5.3.2) on 1, 2 or 4 processors: it updates every id_every
# samples, derived from its schedule ("auto").
[[family]]
arch = "dual-rate"
variant = "identifier"
id_pes = [1, 2, 4]
unit_us = [25.0, 12.5, 8.0, 6.25]
algorithm = ["actc/thesis", "actc/kalman"]
'''

#: The non-adaptive baselines, added to the default in the space ``all``.
BASELINES = '''
# Craig's dual-rate computed torque (Craig 10.5): servo at 250 Hz, model terms at a derived rate.
# Non-adaptive: it uses the nominal model as it is (exact unless model.scale or a payload says otherwise).
[[family]]
arch = "dual-rate"
variant = "model"
period_s = 0.004
unit_us = [25.0, 12.5]
algorithm = ["ct"]

# The PUMA 560's controller (Craig 9.10): a master and one PID joint processor per joint of the loop's
# arm, with the 6503 op times assumed in docs/architectures.md.  Non-adaptive, no model.
[[family]]
arch = "hierarchy"
period_s = 0.000875
master_period_s = 0.028
master_work_us = 20000.0
t_mul_us = 100.0
t_add_us = 10.0
bus_word_us = 10.0
algorithm = ["pid"]
'''

#: Shipped spaces by name.
SPACES = {
    "default": DEFAULT_SPACE,
    "all": "# The space 'all' of archsim recommend: the default space, then the non-adaptive baselines.\n"
           + DEFAULT_SPACE.replace('name = "default"', 'name = "all"', 1) + BASELINES,
}
