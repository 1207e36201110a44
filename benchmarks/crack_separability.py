"""What physics still separates under a protocol's nuisances: the crack index R_c and the best
single half-order line against depth, next to their spread for healthy engines (issue 6).

    python benchmarks/crack_separability.py runs/realistic.h5 [--json]

Reads only what a measurement would give (the noisy stored spectra and the reported rpm), never
the clean diagnostics. Per depth band it prints, for R_c of each channel (lines 41..K over 1..40)
and for the best single line (log amplitude over the channel's in-band RMS, so load scaling
cancels): ROC-AUC cracked vs healthy, and the probability of detection at a 1% false-alarm
threshold set on the healthy samples — once with one threshold for all speeds, once with a
threshold per speed band (resonances sit at fixed Hz, so the healthy spread depends on rpm).
"""

import argparse
import json

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from sklearn.metrics import roc_auc_score

from simulate.dataset import OK, open_dataset, read

DEPTH_BANDS = ((0.02, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 0.5))
RPM_BANDS = 5
IN_BAND = 40


def pod_at(score_healthy, score_cracked, false_alarm=0.01):
    threshold = np.quantile(score_healthy, 1.0 - false_alarm)
    return float(np.mean(score_cracked > threshold))


def per_speed_pod(score, healthy, cracked_mask, rpm, edges, false_alarm=0.01):
    """POD with one 1%-false-alarm threshold per speed band."""
    hits, total = 0, 0
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (rpm >= lo) & (rpm <= hi)
        h, c = score[band & healthy], score[band & cracked_mask]
        if h.size < 20 or c.size == 0:
            continue
        hits += np.sum(c > np.quantile(h, 1.0 - false_alarm))
        total += c.size
    return float(hits / total) if total else float("nan")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("dataset")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with open_dataset(args.dataset) as f:
        ok = read(f, "meta/status") == OK
        spectra = read(f, "spectra")[ok].astype(np.float64)
        depth = read(f, "labels/depth_ratio")[ok]
        cracked = read(f, "labels/crack_present")[ok] == 1
        rpm = read(f, "params/rpm_measured")[ok]
        channels = [c.decode() if isinstance(c, bytes) else str(c) for c in read(f, "axes/channel")]
    healthy = ~cracked
    e_in = np.sum(spectra[:, :, :IN_BAND] ** 2, axis=2)
    e_out = np.sum(spectra[:, :, IN_BAND:] ** 2, axis=2)
    r_c = np.sqrt(e_out / e_in)  # (n, channels)
    lines = np.log(spectra / np.sqrt(e_in / IN_BAND)[:, :, None])  # (n, c, K)
    edges = np.quantile(rpm, np.linspace(0, 1, RPM_BANDS + 1))
    report = {"samples": int(ok.sum()), "healthy": int(healthy.sum()), "bands": []}
    print(f"{args.dataset}: {ok.sum()} ok samples ({healthy.sum()} healthy)")
    print("healthy R_c (median [1%, 99%]): " + ", ".join(
        f"{ch} {np.median(r_c[healthy, i]):.3g} [{np.quantile(r_c[healthy, i], 0.01):.3g}, "
        f"{np.quantile(r_c[healthy, i], 0.99):.3g}]" for i, ch in enumerate(channels)))
    head = f"{'depth a/h':>11} {'n':>5}  " + "  ".join(f"{ch[:10]:>10}" for ch in channels)
    print("\nR_c: AUC / POD at 1% false alarms (one threshold) / POD (threshold per speed band)")
    print(head)
    for lo, hi in DEPTH_BANDS:
        sel = cracked & (depth >= lo) & (depth < hi)
        if sel.sum() < 5:
            continue
        row = {"depth": [lo, hi], "n": int(sel.sum()), "r_c": {}, "best_line": None}
        cells = []
        for i, ch in enumerate(channels):
            y = np.r_[np.zeros(healthy.sum()), np.ones(sel.sum())]
            s = np.r_[r_c[healthy, i], r_c[sel, i]]
            auc = roc_auc_score(y, s)
            pod = pod_at(r_c[healthy, i], r_c[sel, i])
            pod_rpm = per_speed_pod(r_c[:, i], healthy, sel, rpm, edges)
            row["r_c"][ch] = {"auc": auc, "pod_1pct": pod, "pod_1pct_per_speed": pod_rpm,
                              "median": float(np.median(r_c[sel, i]))}
            cells.append(f"{auc:.2f}/{pod:.2f}/{pod_rpm:.2f}")
        # Best single line: chosen (channel, k and sign) on even samples, AUC measured on odd
        # ones — choosing among 6 × K lines on the same samples would flatter it.
        half = np.arange(sel.size) % 2
        pick_h, pick_c = healthy & (half == 0), sel & (half == 0)
        test_h, test_c = healthy & (half == 1), sel & (half == 1)
        y_pick = np.r_[np.zeros(pick_h.sum()), np.ones(pick_c.sum())]
        best = (0.5, 0, 0, 1.0)
        for i in range(len(channels)):
            for k in range(lines.shape[2]):
                auc = roc_auc_score(y_pick, np.r_[lines[pick_h, i, k], lines[pick_c, i, k]])
                if max(auc, 1 - auc) > best[0]:
                    best = (max(auc, 1 - auc), i, k, 1.0 if auc >= 0.5 else -1.0)
        _, i, k, sign = best
        y_test = np.r_[np.zeros(test_h.sum()), np.ones(test_c.sum())]
        held = roc_auc_score(y_test, sign * np.r_[lines[test_h, i, k], lines[test_c, i, k]])
        best = (held, channels[i], k + 1)
        row["best_line"] = {"auc_held_out": held, "channel": channels[i], "k": k + 1}
        report["bands"].append(row)
        print(f"{lo:>5.2f}–{hi:<5.2f} {sel.sum():>5}  " + "  ".join(f"{c:>10}" for c in cells)
              + f"   best line: {best[1]} k={best[2]} AUC {best[0]:.3f} (held out)")
    if args.json:
        print(json.dumps(report))


if __name__ == "__main__":
    main()
