"""Shared timing helper of the benchmark scripts."""
import time


def best_cpu(fn, repeat=1):
    """Best process CPU time of ``repeat`` calls of ``fn`` (robust on a shared machine), and the
    last result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out
