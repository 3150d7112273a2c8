"""How the identified parameters' lag degrades tracking as the arm goes faster: archsim from Python.

A sweep of the default controller (ACTC with the lag-compensated Kalman identifier) over lags 0-6 at three
speeds, its table, and the Timing one shipped architecture would hand the loop.  Run from anywhere:

    python examples/lag_vs_speed.py [OUT_DIR]

It writes its table and plots into OUT_DIR (default: results/examples/lag_vs_speed).
"""

import sys
from pathlib import Path

import archsim

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/examples/lag_vs_speed")
out.mkdir(parents=True, exist_ok=True)

# One run: the default loop at 2.5 m/s with a 3-sample lag.
run = archsim.simulate(speed_m_s=2.5, lag=3)
print(f"one run: {run.summary['verdict']}, max |e| {run.summary['max_abs_error_rad']:.4f} rad")
run.plot(out / "tracking_error.png")

# The lag an architecture's schedule gives, and the run on it.
sched = archsim.schedule("array_shared")
print(f"array_shared: lag {sched.timing.lag_samples}, torque {sched.timing.control_delay_s * 1e3:.2f} ms after its sample")
on_array = archsim.simulate(speed_m_s=2.5, arch="array_shared")
print(f"on array_shared: {on_array.summary['verdict']}, max |e| {on_array.summary['max_abs_error_rad']:.4f} rad")

# A sweep: lags x speeds, stored (a second run computes nothing).
table = archsim.sweep({"lag": range(0, 7), "speed_m_s": [1.25, 2.5, 4.25]}, store=out / "store")
df = table.to_pandas()
print(df.pivot(index="lag_samples", columns="speed_m_s", values="max_abs_error_rad").round(4).to_string())
df.to_csv(out / "table.csv", index=False)
print("wrote", ", ".join(table.plot(out)))
