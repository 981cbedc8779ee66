"""First-call (compile) time of the Numba kernels: cold (empty cache) against warm (cache filled).

Usage::

    .venv/bin/python benchmarks/compile.py [--repeats 2] [--profile [--save after.json] [--before before.json]]
                                           [--warmup]

Each run is a fresh process with its own empty ``NUMBA_CACHE_DIR`` (so the repository's own cache is
neither used nor touched): the cold process runs the stages below in order and fills the cache, then
a second fresh process runs them again on that cache (warm). Stages: ``import starvoronoi``, the
README's quick start (a 20-site bounded diagram), the periodic shell of the paper's 3-site
icosahedral cell, one stretch test of it and its sensitivities. Reported: wall seconds of each stage
and the process's CPU seconds (the machine is shared: repeat and read the spread). ``--warmup`` also
times ``starvoronoi warmup`` on a new empty cache and then the stages in a fresh process, as a user
sees them after installing. ``--profile`` lists, for the cold run, the compile CPU time per kernel
family and module and of the costliest kernels (Numba's compile events, each kernel's own share) and the number of
compiled specializations of every dispatcher that has more than one; ``--save`` writes that profile and the
stage times as JSON, and ``--before`` (such a file of an earlier checkout) puts its numbers beside them.
"""

import argparse
import gc
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

STAGES = ("import", "quick start", "periodic shell", "stretch", "sensitivities")


def _workload():
    """Run the stages in order, yielding each one's name after it ran."""
    import numpy as np

    import starvoronoi as sv
    from starvoronoi.mechanics import Homogenization, Material

    yield "import"

    rng = np.random.default_rng(0)
    sites = rng.uniform(0.1, 0.9, (20, 3))
    metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3))
               .with_radii(rng.uniform(0.6, 1.4, 12)) for _ in sites]
    sv.voronoi(sites, metrics, sv.Box([0, 0, 0], [1, 1, 1]))
    yield "quick start"

    rng = np.random.default_rng(1)
    metrics = [sv.Metric.icosahedron().rotated(rng.uniform(0, 2 * np.pi, 3)) for _ in range(3)]
    shell = sv.UnitCell.random(3, metrics, size=0.01, seed=1).shell_mesh()
    yield "periodic shell"

    sim = Homogenization(shell, Material())
    result = sim.stretch([1.0, 0.0, 0.0], 0.01)
    yield "stretch"

    sim.sensitivities(result)
    yield "sensitivities"


def _compile_profile():
    """Install a listener of Numba's compile events; return a function giving the per-module report."""
    from numba.core import event

    seconds = {}
    # [event data, start, CPU seconds of nested compilations] of the open compilations (CPU time: the
    # machine is shared). A compilation that fails (Numba trying an overload) sends no end event: its
    # entry is dropped when an enclosing one ends.
    stack = []

    class Listener(event.Listener):
        def on_start(self, ev):
            stack.append([ev.data, time.thread_time(), 0.0])

        def on_end(self, ev):
            while stack[-1][0] is not ev.data:
                stack.pop()
            _, start, nested = stack.pop()
            elapsed = time.thread_time() - start
            function = ev.data["dispatcher"].py_func
            name = f"{function.__module__}:{function.__qualname__}"
            seconds[name] = seconds.get(name, 0.0) + elapsed - nested
            if stack:
                stack[-1][2] += elapsed

    event.register("numba:compile", Listener())

    def report():
        from numba.core.registry import CPUDispatcher

        counts = {}
        for obj in gc.get_objects():
            try:
                is_kernel = isinstance(obj, CPUDispatcher) and obj.py_func.__module__.startswith("starvoronoi")
            except ReferenceError:  # a dead weak proxy among the objects
                continue
            if is_kernel:
                # Overloads build one dispatcher per argument types: counted together by name.
                name = f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"
                counts[name] = counts.get(name, 0) + len(obj.signatures)
        return {"seconds": seconds, "signatures": {name: n for name, n in counts.items() if n}}

    return report


def child(profile):
    report = _compile_profile() if profile else None
    start, start_cpu = time.perf_counter(), time.process_time()
    for stage in _workload():
        now, now_cpu = time.perf_counter(), time.process_time()
        print(json.dumps({"stage": stage, "seconds": now - start, "cpu": now_cpu - start_cpu}), flush=True)
        start, start_cpu = now, now_cpu
    if report:
        print(json.dumps({"profile": report()}), flush=True)


def run(cache_dir, profile=False):
    """Stage times of one fresh process on ``cache_dir`` (and its compile profile)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    args = [sys.executable, __file__, "--child"] + (["--profile"] if profile else [])
    out = subprocess.run(args, env=env, check=True, stdout=subprocess.PIPE, text=True).stdout
    times, prof = {}, None
    for line in out.splitlines():
        record = json.loads(line)
        if "stage" in record:
            times[record["stage"]] = (record["seconds"], record["cpu"])
        else:
            prof = record["profile"]
    return times, prof


def run_warmup(cache_dir):
    """``(wall, CPU)`` seconds of ``starvoronoi warmup`` in a fresh process on ``cache_dir`` (CPU of all
    its processes)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "starvoronoi.cli", "warmup"], env=env, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _row(name, pairs):
    """One table row: wall (CPU) seconds of each run."""
    cells = "".join(f"{wall:>8.1f} ({cpu:5.1f})" for wall, cpu in pairs)
    walls = [wall for wall, _ in pairs]
    return f"  {name:<16}{cells}   wall {min(walls):.1f}-{max(walls):.1f}"


def _per_module(prof):
    per_module = {}
    for name, s in prof["seconds"].items():
        module = name.split(":")[0]
        per_module[module] = per_module.get(module, 0.0) + s
    return per_module


# The README's rows: kernel families by module prefix (the first that matches).
FAMILIES = (("mechanics kernels", "starvoronoi.mechanics."), ("diagram kernels", "starvoronoi.diagram."),
            ("periodic kernels", "starvoronoi.periodic."), ("other starvoronoi kernels", "starvoronoi."),
            ("Numba's own (arrays, sorting, typed containers, strings)", "numba."))


def _per_family(prof):
    per_family = {}
    for module, s in _per_module(prof).items():
        family = next((name for name, prefix in FAMILIES if module.startswith(prefix)), "other")
        per_family[family] = per_family.get(family, 0.0) + s
    return per_family


def _family_table(prof, before=None):
    """Compile CPU seconds per kernel family (and of an earlier profile ``before``)."""
    after = _per_family(prof)
    earlier = _per_family(before) if before else {}
    print("cold compile CPU seconds per kernel family" + (", before -> after:" if before else ":"))
    for family in [name for name, _ in FAMILIES] + ["other"]:
        if family in after or family in earlier:
            was = f"{earlier.get(family, 0.0):8.1f} ->" if before else ""
            print(f"  {family:<58}{was}{after.get(family, 0.0):6.1f}")


def _module_table(prof, before=None):
    """Compile CPU seconds per module (and of an earlier profile ``before``, if given), largest first."""
    after = _per_module(prof)
    earlier = _per_module(before) if before else {}
    print("cold compile CPU seconds per module (each kernel's own, nested compilations subtracted)"
          + (", before -> after:" if before else ":"))
    for module in sorted(set(after) | set(earlier), key=lambda m: -max(after.get(m, 0.0), earlier.get(m, 0.0))):
        was = f"{earlier.get(module, 0.0):8.1f} ->" if before else ""
        print(f"  {module:<48}{was}{after.get(module, 0.0):6.1f}")
    was = f"{sum(earlier.values()):8.1f} ->" if before else ""
    print(f"  {'all compilation':<48}{was}{sum(after.values()):6.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=1, help="cold+warm pairs, each on a new empty cache")
    parser.add_argument("--profile", action="store_true", help="compile time per module, specialization counts")
    parser.add_argument("--warmup", action="store_true",
                        help="also: `starvoronoi warmup` on a new empty cache, then the stages in a fresh process")
    parser.add_argument("--save", metavar="JSON", help="with --profile: write the stage times and the profile here")
    parser.add_argument("--before", metavar="JSON", help="with --profile: a --save file to compare with")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.profile)
        return
    cold, warm, prof = [], [], None
    for r in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="starvoronoi-numba-") as cache_dir:
            times, p = run(cache_dir, profile=args.profile and r == 0)
            cold.append(times)
            prof = prof or p
            warm.append(run(cache_dir)[0])
    warmups, after_warmup = [], []
    for r in range(args.repeats if args.warmup else 0):
        with tempfile.TemporaryDirectory(prefix="starvoronoi-numba-") as cache_dir:
            warmups.append(run_warmup(cache_dir))
            after_warmup.append(run(cache_dir)[0])
    print(f"seconds per stage, wall (CPU of the process), fresh process, {args.repeats} run(s) (columns)")
    tables = [("cold (empty cache)", cold), ("warm (cache filled by the cold run)", warm)]
    if warmups:
        print(_row("starvoronoi warmup (all its processes' CPU)", warmups))
        tables.append(("after `starvoronoi warmup`", after_warmup))
    for label, runs in tables:
        print(label)
        for stage in STAGES:
            print(_row(stage, [t[stage] for t in runs]))
        print(_row("total", [tuple(map(sum, zip(*t.values()))) for t in runs]))
    if prof:
        if args.save:
            with open(args.save, "w") as f:
                json.dump({"cold": cold[0], "profile": prof}, f)
        before = None
        if args.before:
            with open(args.before) as f:
                before = json.load(f)
        _family_table(prof, before and before["profile"])
        _module_table(prof, before and before["profile"])
        if before:
            print("cold stage CPU seconds, before -> after:")
            for stage in STAGES:
                print(f"  {stage:<16}{before['cold'][stage][1]:8.1f} ->{cold[0][stage][1]:6.1f}")
            print(f"  {'total':<16}{sum(t[1] for t in before['cold'].values()):8.1f} ->"
                  f"{sum(t[1] for t in cold[0].values()):6.1f}")
        print("the 15 costliest kernels:")
        for name, s in sorted(prof["seconds"].items(), key=lambda kv: -kv[1])[:15]:
            print(f"  {name:<64}{s:8.1f}")
        counts = prof["signatures"]
        print(f"dispatchers compiled: {len(counts)}, specializations: {sum(counts.values())}; more than one:")
        for name, n in sorted(counts.items(), key=lambda kv: -kv[1]):
            if n > 1:
                print(f"  {name:<64}{n:4d}")


if __name__ == "__main__":
    main()
