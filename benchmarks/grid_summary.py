"""Issue 5's agreement grid summed: the counts of checks each clause passes, from the JSON files of
one or more `fast_vs_reference.py --json` runs (the grid runs as two processes, so its results
come in two files).

    python benchmarks/grid_summary.py A.json B.json

A check is one channel of one case. Clauses, as fast_vs_reference.py decides them: the fast
solver's median line error ≤ the reference's; its R_c error ≤ the reference's (cracked cases
only); "ok" = every clause, the torsion and axial lines within 1% included. Files that keep each
channel's worst line error (since `--truth exact`) also get the 1% clause's tally for both solvers
and the fast solver's largest torsion and axial errors.
"""

import argparse
import json


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("results", nargs="+", metavar="OUT.json")
    args = parser.parse_args()
    rows = []
    for path in args.results:
        with open(path) as f:
            rows.extend(json.load(f))
    median = rc = rc_checks = passed = only_lines = cases_passed = 0
    per_slice: dict[tuple, int] = {}
    for row in rows:
        cracked = row["element"] is not None and row["depth"] > 0
        case_passed = True
        for check in row["channels"].values():
            median_ok = check["median_fast"] <= check["median_ref"]
            rc_ok = (not cracked) or check["rc_fast"] <= check["rc_ref"]
            median += median_ok
            if cracked:
                rc_checks += 1
                rc += rc_ok
            passed += check["ok"]
            only_lines += (not check["ok"]) and median_ok and rc_ok
            case_passed &= check["ok"]
            key = (row["rpm"], "all" if row["harmonics"] is None else row["harmonics"])
            per_slice[key] = per_slice.get(key, 0) + check["ok"]
        cases_passed += case_passed
    n = sum(len(row["channels"]) for row in rows)
    print(f"{len(rows)} cases, {n} checks: median error <= the reference's in {median}/{n}, R_c error in "
          f"{rc}/{rc_checks}, all clauses in {passed}/{n}, every channel of a case in {cases_passed}/{len(rows)}")
    print(f"{n - passed} checks over, {only_lines} of them only on 'torsion and axial lines within 1%'")
    print("checks passing per slice (rpm, harmonics): " + ", ".join(
        f"{rpm:.0f} rpm {harm}: {count}" for (rpm, harm), count in sorted(per_slice.items(), key=lambda kv: (kv[0][0], str(kv[0][1])))))
    worst = [(check["worst_fast"], check["worst_ref"], ch, row) for row in rows
             for ch, check in row["channels"].items() if ch in ("torsion", "axial") and "worst_fast" in check]
    if worst:
        print(f"torsion and axial lines within 1%: fast {sum(w < 0.01 for w, _, _, _ in worst)}/{len(worst)}, "
              f"reference {sum(r < 0.01 for _, r, _, _ in worst)}/{len(worst)}; the fast solver's largest:")
        for w, r, ch, row in sorted(worst, key=lambda x: -x[0])[:8]:
            case = (f"element {row['element']} a/h {row['depth']:.2f}" if row["element"] else "no crack")
            print(f"    {w:.2e} (reference {r:.2e}) {ch}, {row['rpm']:.0f} rpm, "
                  f"{'all' if row['harmonics'] is None else row['harmonics']} harmonics, {case}")


if __name__ == "__main__":
    main()
