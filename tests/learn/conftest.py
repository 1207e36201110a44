"""A small learnable dataset for the learn tests, generated once per session.

The smoke protocol with the paper's excitation (40 harmonics, identical cylinders, no noise) and
96 samples: a crack is then visible above k = 40, so a working pipeline must beat chance by far.
It also keeps the clean signals, for the diagnosis tests, and the lines' phases (which change no
other bit: tests/simulate/test_generate.py), for the phase inputs.
"""

from pathlib import Path

import pytest

from learn.train import TrainConfig, train
from simulate.generate import generate
from simulate.protocol import load_config

ROOT = Path(__file__).resolve().parents[2]
# A model small enough to train in seconds that still learns the learnable set (67 training
# simulations: no bottleneck, whose projection to 8 of 16 channels costs it the margin here).
# Its 25 epochs' best one is kept, without the shipped config's weight averaging and phase inputs
# (each tested on its own).
TINY = TrainConfig(epochs=25, patience=25, batch_size=32, width=8, hidden=32, bottleneck=0, seed=3, average_last=0,
                   phase_inputs="none")


def learnable_config(tmp: Path, samples: int = 96) -> Path:
    text = (ROOT / "data" / "configs" / "smoke.toml").read_text()
    text = text.replace("samples = 12", f"samples = {samples}")
    text = text.replace('harmonics = "all"', "harmonics = 40")
    text = text.replace("snr_db = [20.0, 40.0]", "")
    for key in ("peak_pressure_scatter = 0.05", "peak_angle_scatter_deg = 2.0", "weak_probability = 0.2",
                "misfire_probability = 0.1"):
        text = text.replace(key, key.split("=")[0] + "= 0")
    text = text.replace('"../crankshafts/', f'"{ROOT}/data/crankshafts/')
    path = tmp / "learnable.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def learnable(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("learn")
    config = load_config(learnable_config(tmp))
    out = tmp / "learnable.h5"
    generate(config, out, workers=2, store_signals=True, store_phases=True, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_run(learnable, tmp_path_factory):
    """(RUN_DIR, training summary) of the tiny model trained on the learnable set."""
    out = tmp_path_factory.mktemp("run")
    summary = train(learnable, out, TINY, progress=False)
    return out, summary
