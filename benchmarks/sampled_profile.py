"""Where the kernel's time goes, by sampling: ``perf record -e cpu-clock`` attached to this
process while it repeats warm runs, then the samples grouped by shared object.

Usage: python benchmarks/sampled_profile.py {circle,batch} OUT.data
Prints one JSON line: the share of samples in the compiled kernel (numba's "[JIT]" code or the
ahead-of-time module), libm, the operating system kernel and the rest. Run by ``benchmarks/run.py`` when ``perf`` exists.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import formflight as ff  # noqa: E402
import run as bench  # noqa: E402


def main() -> None:
    which, data = sys.argv[1], sys.argv[2]
    if which == "circle":
        s = bench.circle_nststsm()
        s = s.with_sim(record_every=s.sim.n_steps)
        work, reps = (lambda: ff.simulate(s)), 10
    else:
        runs = bench.monte_carlo(100)
        work, reps = (lambda: ff.simulate_batch(runs)), 2
    work()  # warm
    perf = subprocess.Popen(["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000", "-o", data,
                             "-p", str(os.getpid())], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)  # perf attaches
    for _ in range(reps):
        work()
    perf.send_signal(signal.SIGINT)
    perf.wait()
    rep = subprocess.run(["perf", "report", "-i", data, "--no-children", "--sort", "dso", "-g", "none",
                          "--stdio"], capture_output=True, text=True).stdout
    share = {"jit": 0.0, "libm": 0.0, "os_kernel": 0.0, "other": 0.0}
    for line in rep.splitlines():
        parts = line.split()
        if not parts or not parts[0].endswith("%"):
            continue
        pct, dso = float(parts[0].rstrip("%")), " ".join(parts[1:])
        # the compiled kernel: numba's JIT code ("[JIT]"), or the ahead-of-time module (_kernel_aot...so)
        key = ("jit" if "[JIT]" in dso or "_kernel_aot" in dso else "libm" if "libm" in dso else
               "os_kernel" if "kernel.kallsyms" in dso or dso == "[kernel]" else "other")
        share[key] += pct
    print(json.dumps(share))


if __name__ == "__main__":
    main()
