"""Training steps of the shipped network with glibc's default malloc against
``simulate.numerics.reuse_freed_memory`` (freed blocks of up to 32 MiB kept for reuse), each in a
process of its own (malloc's settings are per process), alternating, on the same random batches:
milliseconds a step (wall), user and system CPU a step, minor page faults a step, and the ratio.

    python benchmarks/bench_allocator.py [--steps 40] [--repeats 2] [--threads 2] [--config data/configs/train_default.toml]

The network is the config's (the shipped one: 24 input rows × 600 lines, width 32, bottleneck 8), the
batch its batch size; only the allocator differs between the two columns.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r"""
import json, resource, sys, time
import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import torch
from learn.model import CrackNet, ModelConfig
from learn.train import _losses, load_train_config
from simulate.numerics import reuse_freed_memory

config, steps, threads, reuse = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "1"
applied = reuse_freed_memory() if reuse else False
cfg = load_train_config(config)
torch.set_num_threads(threads)
torch.manual_seed(0)
model = CrackNet(ModelConfig(channels=24, half_orders=600, webs=8, width=cfg.width, hidden=cfg.hidden,
                             dropout=cfg.dropout, bottleneck=cfg.bottleneck, use_rpm=cfg.use_rpm))
opt = torch.optim.AdamW(model.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
n = 16 * cfg.batch_size
x, rpm = torch.randn(n, 24, 600), torch.randn(n)
cracked, depth, web = (torch.rand(n) > 0.5).float(), 0.5 * torch.rand(n), torch.randint(0, 8, (n,))
gen = torch.Generator().manual_seed(0)

def step():
    b = torch.randperm(n, generator=gen)[:cfg.batch_size]
    loss, _ = _losses(model(x[b], rpm[b]), cracked[b], depth[b], web[b], cfg, rpm[b])
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()

for _ in range(3):
    step()
r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
for _ in range(steps):
    step()
wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"applied": applied, "ms": 1e3 * wall / steps, "user_ms": 1e3 * (r1.ru_utime - r0.ru_utime) / steps,
                  "sys_ms": 1e3 * (r1.ru_stime - r0.ru_stime) / steps, "faults": (r1.ru_minflt - r0.ru_minflt) / steps,
                  "weights": float(sum(p.double().sum() for p in model.parameters()))}))
"""


def run(config: str, steps: int, threads: int, reuse: bool) -> dict:
    out = subprocess.run([sys.executable, "-c", WORKER, config, str(steps), str(threads), "1" if reuse else "0"],
                         cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--config", default=str(ROOT / "data" / "configs" / "train_default.toml"))
    args = parser.parse_args()
    rows = {False: [], True: []}
    for _ in range(args.repeats):
        for reuse in (False, True):
            rows[reuse].append(run(args.config, args.steps, args.threads, reuse))
    print(f"{args.steps} training steps a run, {args.threads} threads, batch of {Path(args.config).name}")
    print("allocator            run   ms/step  user ms  sys ms  minor faults/step")
    for reuse, name in ((False, "glibc default"), (True, "reuse_freed_memory")):
        for i, r in enumerate(rows[reuse]):
            print(f"{name:20s} {i + 1:3d}  {r['ms']:8.0f} {r['user_ms']:8.0f} {r['sys_ms']:7.0f}  {r['faults']:10.0f}")
    if not all(r["applied"] for r in rows[True]):
        print("reuse_freed_memory changed nothing here (not glibc): both columns are glibc's default")
    best = {k: min(r["ms"] for r in v) for k, v in rows.items()}
    same = len({r["weights"] for r in rows[False] + rows[True]}) == 1
    print(f"ratio (best of each): {best[False] / best[True]:.2f}x faster with reuse_freed_memory; "
          f"weights after the steps {'identical' if same else 'DIFFERENT'} in every run")


if __name__ == "__main__":
    main()
