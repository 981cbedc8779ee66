"""Peak memory of ``sv.voronoi`` per site (measured, not asserted).

    .venv/bin/python benchmarks/voronoi_memory.py                    # 500, 1000, 2000 sites (~2 min)
    .venv/bin/python benchmarks/voronoi_memory.py --sizes 2000 8000 16000   # the issue's sizes (long)

Each size runs in a fresh child process (peak RSS is a process's high-water mark): a 200-site JIT warm-up,
then ``sv.voronoi`` on ``n`` uniform random sites in the unit box with rotated icosahedra from a pool of 256
metrics (seed 3, ``benchmarks/voronoi.py``'s ``random_case``). Printed per size: the time, the peak RSS
(``ru_maxrss``), the RSS after the warm-up, and the difference per site; then the ratio of the largest
size's memory per site to the smallest's (1 = memory linear in n).
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, {backend!r})
sys.path.insert(0, {root!r} + "/benchmarks")
import starvoronoi as sv
from voronoi import random_case

def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20

sv.voronoi(*random_case(200, seed=99))
base = rss_mb()
sites, metrics, box = random_case({n}, seed=3, pool=256)
t = time.perf_counter()
d = sv.voronoi(sites, metrics, box)
print(json.dumps({{"n": {n}, "time": time.perf_counter() - t, "base_mb": base,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""


def measure(n, backend):
    out = subprocess.run([sys.executable, "-c", _CHILD.format(root=str(ROOT), backend=backend, n=n)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[500, 1000, 2000])
    parser.add_argument("--backend", default=str(ROOT / "backend"),
                        help="the package's sources to measure (another checkout's backend, for a before/after)")
    args = parser.parse_args()
    rows = []
    for n in args.sizes:
        r = measure(n, args.backend)
        r["kb_per_site"] = (r["peak_mb"] - r["base_mb"]) * 1024 / n
        rows.append(r)
        print(f"{n:7d} sites  {r['time']:7.1f} s  peak {r['peak_mb']:8.0f} MB  (after warm-up {r['base_mb']:.0f} MB)"
              f"  {r['kb_per_site']:6.0f} kB per site", flush=True)
    if len(rows) > 1:
        print(f"memory per site, {rows[-1]['n']} / {rows[0]['n']} sites: "
              f"{rows[-1]['kb_per_site'] / rows[0]['kb_per_site']:.2f}")


if __name__ == "__main__":
    main()
