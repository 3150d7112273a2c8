"""Which machine to build: three shipped architectures at the thesis's 25 us a unit, at two speeds.

    python examples/compare_architectures.py [OUT_DIR]

Each row is one architecture's schedule (its lag and control delay, from the DES) injected into the closed
loop that runs the algorithm the architecture was built for.  OUT_DIR (default results/examples/compare)
gets the table and the plots ``archsim compare`` draws.
"""

import sys
from pathlib import Path

import archsim

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/examples/compare")
out.mkdir(parents=True, exist_ok=True)

table = archsim.compare(["array_thesis", "array_shared", "dual_rate_craig"], speeds=[1.25, 4.25],
                        store=out / "store")
df = table.to_pandas()
print(df[["config", "algorithm", "speed_m_s", "lag_samples", "control_delay_s", "max_abs_error_rad",
          "verdict"]].to_string(index=False))
df.to_csv(out / "compare.csv", index=False)
print("wrote", ", ".join(table.plot(out)))
