"""The CPU dropout kernel: one product forward and backward (since session 23) against the
masked fill and product it was before, forward + backward, as a ratio in one run.

:func:`masked_fill_dropout` is the former kernel, kept as the reference: the same 15-bit mask
from the same draws, then ``masked_fill`` and the scale. For float32 both give the same values
and gradients (``tests/test_benchmarks.py`` checks it). Each shape is timed alternating between
the two, ``--repeats`` times, and the medians are reported; the default shapes are those of the
``cpu`` preset's describer (attention weights [batch, heads, tokens, tokens], activations
[batch, tokens, d_model]) and skill VAE (activations [batch, steps, d_ff]).

    .venv/bin/python benchmarks/dropout_kernel.py --threads 1
    .venv/bin/python benchmarks/dropout_kernel.py --threads 1 --dtype bfloat16 --json
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import torch

from slhsp.models.dropout import LEVELS, dropout

SHAPES = ((32, 4, 46, 46), (32, 46, 128), (16, 120, 256))


def masked_fill_dropout(x: torch.Tensor, p: float) -> torch.Tensor:
    """The kernel until session 23: the mask of :func:`~slhsp.models.dropout.dropout`, a
    masked fill, then the scale."""
    keep = round((1.0 - p) * LEVELS)
    count = x.numel()
    draws = torch.empty((count + 3) // 4, dtype=torch.int64).random_()
    dropped = (draws.view(torch.int16)[:count] & (LEVELS - 1)) >= keep
    return x.masked_fill(dropped.view(x.shape), 0.0) * (LEVELS / keep)


def seconds_per_call(
    kernel: Callable[[torch.Tensor, float], torch.Tensor], x: torch.Tensor, p: float, calls: int
) -> float:
    """Mean seconds of one forward + backward of ``kernel`` on ``x`` (after 3 untimed calls)."""
    for _ in range(3):
        kernel(x, p).sum().backward()
    started = time.perf_counter()
    for _ in range(calls):
        kernel(x, p).sum().backward()
    return (time.perf_counter() - started) / calls


def main() -> None:
    """Time both kernels on each shape, alternating; print the medians and ratios (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--dtype", choices=("float32", "bfloat16"), default="float32")
    parser.add_argument("--p", type=float, default=0.1, help="dropout rate")
    parser.add_argument("--calls", type=int, default=50, help="calls per timing")
    parser.add_argument("--repeats", type=int, default=3, help="alternating timings (median)")
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    kernels = {"masked_fill": masked_fill_dropout, "product": dropout}
    rows = []
    for shape in SHAPES:
        x = torch.randn(shape, dtype=getattr(torch, args.dtype), requires_grad=True)
        times: dict[str, list[float]] = {name: [] for name in kernels}
        for _ in range(args.repeats):
            for name, kernel in kernels.items():
                times[name].append(seconds_per_call(kernel, x, args.p, args.calls))
        before, after = (statistics.median(times[name]) for name in kernels)
        rows.append(
            {
                "shape": list(shape),
                "masked_fill_us": round(before * 1e6, 1),
                "product_us": round(after * 1e6, 1),
                "speedup": round(before / after, 3),
            }
        )
    if args.json:
        print(json.dumps({"dtype": args.dtype, "threads": args.threads, "rows": rows}))
        return
    for row in rows:
        print(
            f"{row['shape']} {args.dtype}: masked fill {row['masked_fill_us']} us, product "
            f"{row['product_us']} us, x{row['speedup']} (forward + backward, "
            f"{args.threads} thread(s))"
        )


if __name__ == "__main__":
    main()
