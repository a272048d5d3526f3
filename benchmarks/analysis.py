"""Benchmark of the analysis of a paper-sized SIMULATED study (518 respondents, §8.1).

``python -m benchmarks analysis [--participants 518] [--n-boot 9999] [--repeats 3]``.
Times each step a study's analysis notebook runs — simulate, write and read the response
CSV, score and average, the Wilcoxon results table (t and bootstrap CIs), the expert-vs-
novice table, Figure 8 as PNG + SVG — and the exact null distributions at the paper's sizes.
Reports the best of ``--repeats`` wall times per step. Writes ``reports/bench/analysis.csv``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import pandas as pd

from studykit import analysis as sa
from benchmarks import write_csv
from studykit.errors import StudykitWarning

__all__ = ["main"]


def _best_of(repeats: int, step) -> tuple[float, object]:
    best, value = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        value = step()
        best = min(best, time.perf_counter() - start)
    return best, value


def main(argv: list[str] | None = None) -> pd.DataFrame:
    parser = argparse.ArgumentParser(prog="python -m benchmarks analysis",
                                     description=__doc__)
    parser.add_argument("--participants", type=int, default=518)
    parser.add_argument("--n-boot", type=int, default=9999)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)

    rows = []
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)  # the missing answers are wanted
        folder = Path(tmp)

        def record(step: str, seconds: float, detail: str) -> None:
            rows.append({"step": step, "seconds": round(seconds, 4), "detail": detail})

        t, sim = _best_of(args.repeats, lambda: sa.simulate_responses(
            args.participants, missing_rate=0.01, seed=1))
        record("simulate_responses", t, f"{len(sim)} answers")
        csv_path = folder / "responses.csv"
        t, _ = _best_of(args.repeats, lambda: sa.write_responses(sim, csv_path))
        record("write_responses", t, f"{csv_path.stat().st_size / 1e3:.0f} kB")
        t, responses = _best_of(args.repeats, lambda: sa.load_responses(csv_path))
        record("load_responses", t, "validate + parse")
        t, means = _best_of(args.repeats, lambda: sa.participant_means(sa.score(responses)))
        record("score + participant_means", t, f"{len(means)} means")
        t, table = _best_of(args.repeats, lambda: sa.results_table(
            means, padjust="holm", n_boot=args.n_boot))
        record("results_table", t, f"{len(table)} Wilcoxon rows, {args.n_boot} BCa resamples")
        t, _ = _best_of(args.repeats, lambda: sa.expert_novice_table(means, padjust="holm"))
        record("expert_novice_table", t, "4 Mann-Whitney rows")
        t, _ = _best_of(args.repeats, lambda: sa.save_figure(sa.plot_results(table),
                                                             folder / "fig8"))
        record("plot_results + save_figure", t, "PNG 200 dpi + SVG")
        t, _ = _best_of(args.repeats, lambda: sa.signed_rank_pmf(279))
        record("signed_rank_pmf(279)", t, "exact V distribution, paper's INTENT n")
        t, _ = _best_of(args.repeats, lambda: sa.mannwhitney_counts(58, 181))
        record("mannwhitney_counts(58, 181)", t, "exact U counts, paper's group sizes")

    frame = pd.DataFrame(rows)
    with pd.option_context("display.width", 120):
        print(frame.to_string(index=False))
    path = write_csv(frame, "analysis")
    print(f"wrote {path}")
    return frame


if __name__ == "__main__":
    main()
