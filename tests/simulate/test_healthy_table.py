"""The nominal healthy engine's table (simulate/healthy_table.py): what it holds, how it is read."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from simulate.errors import InputError
from simulate.generate import sample_lines
from simulate.healthy_table import build_healthy_table, load_table, nominal_lines, save_table
from simulate.protocol import band_lines, draw_sample, load_config, sample_case

ROOT = Path(__file__).resolve().parents[2]
SMOKE = (ROOT / "data" / "configs" / "smoke.toml").read_text()


def nominal_config(tmp_path):
    """The smoke protocol without nuisances, the crack element in its intact form."""
    text = SMOKE.replace('"../crankshafts/', f'"{ROOT}/data/crankshafts/')
    for key in ("peak_pressure_scatter = 0.05", "peak_angle_scatter_deg = 2.0", "weak_probability = 0.2",
                "misfire_probability = 0.1", "bearing_stiffness = 0.2", "damping = 0.3", "dashpot = 0.3",
                "section = 0.02"):
        text = text.replace(key, key.split("=")[0] + "= 0")
    text = text.replace("webs = [16, 23]", 'webs = [16, 23]\nclosed_element = "intact"')
    path = tmp_path / "nominal.toml"
    path.write_text(text)
    return load_config(path)


@pytest.fixture(scope="module")
def table_and_config(tmp_path_factory):
    config = nominal_config(tmp_path_factory.mktemp("table"))
    return build_healthy_table(config, rpm_step=0.1, pressure_step_mpa=3.0, progress=False), config


def test_grid_covers_the_reported_speeds_and_the_loads(table_and_config):
    table, config = table_and_config
    assert table.rpm[0] < config.rpm_range[0] * (1 - config.rpm_jitter)
    assert table.rpm[-1] > config.rpm_range[1] * (1 + config.rpm_jitter)
    assert np.allclose(np.diff(np.log(table.rpm)), np.log(1.1))
    assert table.pressure_mpa[0] == pytest.approx(4.0) and table.pressure_mpa[-1] >= 7.0 - 1e-9
    assert table.log_lines.shape == (table.rpm.size, table.pressure_mpa.size, len(config.channels), 80)


def test_table_is_the_protocols_healthy_twin_of_a_nominal_engine(table_and_config):
    # The protocol's own healthy twin (the closed crack element at the draw's web, intact form) on
    # a nuisance-free engine is the engine the table holds: at a grid speed and pressure the two
    # agree to the float32 the table is stored in.
    table, config = table_and_config
    rpm, p = float(table.rpm[3]), float(table.pressure_mpa[1])
    draw = replace(draw_sample(config, 0), rpm=rpm, rpm_measured=rpm, peak_pressure_pa=p * 1e6,
                   cylinder_peak_pressure_pa=(p * 1e6,) * 4)
    n = band_lines(config.half_orders, config.max_hz, rpm, config.min_half_orders)
    _, _, twin = sample_lines(config, sample_case(config, draw), n)
    lines, used = table.lines(np.array([rpm]), np.array([p]))
    assert used[0] == p
    strong = twin > 1e-4 * twin.max(axis=1, keepdims=True)
    assert strong.sum() > 100
    assert np.max(np.abs(lines[0] - np.log10(twin))[strong]) < 1e-5


def test_pressure_is_found_from_the_in_band_lines(table_and_config):
    table, config = table_and_config
    rpm = float(table.rpm[5])
    for p in table.pressure_mpa:
        x = np.log10(nominal_lines(config, rpm, float(p)))[None].astype(np.float32)
        _, fitted = table.lines(np.array([rpm]), log_x=x)
        assert fitted[0] == pytest.approx(p, abs=1e-9)


def test_between_grid_speeds_the_reading_interpolates(table_and_config):
    # Linear in log speed: between two grid speeds the strong in-band lines (the load's, smooth
    # away from resonances) stay between their neighbours' values to within a few per cent.
    table, config = table_and_config
    lo, hi = table.rpm[4], table.rpm[5]
    mid = float(np.sqrt(lo * hi))
    lines, _ = table.lines(np.array([mid]), np.array([table.pressure_mpa[0]]))
    assert np.allclose(lines[0], 0.5 * (table.log_lines[4, 0] + table.log_lines[5, 0]), atol=1e-5, equal_nan=True)


def test_speed_outside_the_table_is_one_line(table_and_config):
    table, _ = table_and_config
    with pytest.raises(InputError, match="outside the healthy table") as info:
        table.lines(np.array([5000.0]), np.array([5.0]))
    assert "\n" not in str(info.value)


def test_saved_table_round_trips_and_foreign_files_are_refused(table_and_config, tmp_path):
    table, _ = table_and_config
    path = tmp_path / "t.npz"
    save_table(table, path)
    again = load_table(path)
    assert again.sha256 == table.sha256 and again.channels == table.channels
    assert [p.name for p in tmp_path.iterdir()] == ["t.npz"]  # no partial file left beside it
    with pytest.raises(InputError, match=r"^--out .*missing/t\.npz: folder .*missing does not exist \(make it first: mkdir -p .*missing\)$"):
        save_table(table, tmp_path / "missing" / "t.npz")
    np.savez(tmp_path / "foreign.npz", a=np.zeros(3))
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    truncated = tmp_path / "cut.npz"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    for bad, words in ((tmp_path / "foreign.npz", "not a crankcrack healthy table"),
                       (tmp_path / "junk.npz", "not a crankcrack healthy table"),
                       (truncated, "not a crankcrack healthy table"), (tmp_path / "none.npz", "no such file")):
        with pytest.raises(InputError, match=words) as info:
            load_table(bad)
        assert "\n" not in str(info.value)


def test_a_grid_of_more_points_than_a_table_can_hold_is_refused_before_it_is_built(tmp_path):
    config = nominal_config(tmp_path)
    for steps in ({"rpm_step": 1e-9}, {"pressure_step_mpa": 1e-9}):  # a hang, and an out-of-memory kill, before
        with pytest.raises(InputError, match=r"^healthy table: .* simulations; at most 100,000"):
            build_healthy_table(config, progress=False, **steps)


def test_the_command_refuses_a_missing_out_folder_before_simulating(tmp_path, capsys, monkeypatch):
    from simulate import healthy_table
    from simulate.cli import main

    config = tmp_path / "smoke.toml"
    config.write_text(SMOKE.replace('"../crankshafts/', f'"{ROOT}/data/crankshafts/'))
    monkeypatch.setattr(healthy_table, "build_healthy_table", lambda *a, **k: pytest.fail("simulated first"))
    assert main(["healthy-table", str(config), "--out", str(tmp_path / "missing" / "t.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--out" in err and "folder" in err and "does not exist" in err and "\n" not in err
