"""Dataset protocols (simulate/protocol.py): validation of every key, the shipped configs, draws."""

import math
from pathlib import Path

import numpy as np
import pytest

from simulate.errors import InputError
from simulate.protocol import crack_webs, draw_sample, load_config, sample_case

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "data" / "configs"
SMOKE = (CONFIGS / "smoke.toml").read_text()


def write(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text.replace('"../crankshafts/', f'"{ROOT}/data/crankshafts/'))
    return p


@pytest.mark.parametrize("name", ["paper", "realistic", "realistic_shifted", "smoke", "demo",
                                  "realistic_snr20", "realistic_snr30", "realistic_snr40", "realistic_hz",
                                  "realistic_hz_snr30", "realistic_union", "realistic_union_snr30",
                                  "realistic_union_no_nuisance", "realistic_union_no_nuisance_snr30",
                                  "realistic_union_intact", "realistic_union_intact_snr30",
                                  "realistic_wide", "realistic_wide_snr30"])
def test_shipped_configs_load(name):
    c = load_config(CONFIGS / f"{name}.toml")
    assert c.samples >= 1 and c.webs
    if name == "demo":  # `make demo` simulates healthy engines as uncracked ones
        assert c.closed_element == "intact"
    if name.startswith("realistic_hz"):  # the band fixed at 3 kHz: 600 lines at 600 rpm, 120 at 3,000
        from simulate.protocol import band_lines

        assert c.max_hz == 3000.0 and band_lines(c.half_orders, c.max_hz, c.rpm_range[0]) == 600
        assert band_lines(c.half_orders, c.max_hz, c.rpm_range[1]) == 120 and c.harmonics is None
    if name.startswith("realistic_union"):  # at least 3 kHz and at least 240 half-orders
        from simulate.protocol import band_lines

        lines = [band_lines(c.half_orders, c.max_hz, rpm, c.min_half_orders) for rpm in (600.0, 1000.0, 3000.0)]
        assert lines == [600, 360, 240] and c.harmonics is None
    if name == "realistic_union_snr30":
        assert c.snr_db_range == (30.0, 30.0) and c.seed != load_config(CONFIGS / "realistic_union.toml").seed
    elif name.startswith("realistic_union_no_nuisance"):  # the union protocol with every nuisance at zero
        import dataclasses

        union = load_config(CONFIGS / ("realistic_union_snr30.toml" if name.endswith("snr30") else "realistic_union.toml"))
        nuisances = ("pressure_scatter", "angle_scatter_deg", "weak_probability", "misfire_probability",
                     "bearing_stiffness_tolerance", "damping_tolerance", "dashpot_tolerance", "section_tolerance")
        assert all(getattr(c, k) == 0.0 for k in nuisances) and all(getattr(union, k) > 0.0 for k in nuisances)
        same = ("webs", "healthy_fraction", "depth_range", "rpm_range", "peak_pressure_range_pa", "harmonics",
                "half_orders", "max_hz", "min_half_orders", "channels", "snr_db_range", "hysteresis_relative",
                "steady_tolerance")
        assert all(getattr(c, k) == getattr(union, k) for k in same), dataclasses.asdict(c).keys()
    elif name.startswith("realistic_union_intact"):
        # The acceptance protocol of the classifier (since 2026-12-17, run with --samples 25000 /
        # 5000): the union protocol with healthy engines that are the uncracked engine; nothing
        # else differs, so sample i is the union's sample i but for the element form.
        import dataclasses

        union = load_config(CONFIGS / ("realistic_union_snr30.toml" if name.endswith("snr30") else "realistic_union.toml"))
        assert c.closed_element == "intact" and union.closed_element == "paper"
        differ = {f.name for f in dataclasses.fields(c) if getattr(c, f.name) != getattr(union, f.name)}
        assert differ == {"closed_element", "samples", "text", "source"}, differ
    elif name.startswith("realistic_wide"):
        # The 6 kHz band: realistic_union_intact's draws (same seed), only the band differs — 600
        # lines (3 kHz) at 600 rpm, 6 kHz from 1,200 rpm, 240 half-orders at 3,000 rpm.
        import dataclasses

        from simulate.protocol import band_lines

        intact = load_config(CONFIGS / ("realistic_union_intact_snr30.toml" if name.endswith("snr30")
                                        else "realistic_union_intact.toml"))
        differ = {f.name for f in dataclasses.fields(c) if getattr(c, f.name) != getattr(intact, f.name)}
        assert differ == {"max_hz", "samples", "text", "source"}, differ
        lines = [band_lines(c.half_orders, c.max_hz, rpm, c.min_half_orders) for rpm in (600.0, 1200.0, 1500.0, 3000.0)]
        assert c.max_hz == 6000.0 and lines == [600, 600, 480, 240]
    elif name == "realistic_hz_snr30":
        assert c.snr_db_range == (30.0, 30.0) and c.seed != load_config(CONFIGS / "realistic_hz.toml").seed
    elif name.startswith("realistic_snr"):
        snr = float(name[-2:])
        assert c.snr_db_range == (snr, snr) and c.seed != load_config(CONFIGS / "realistic.toml").seed
    elif name.startswith("realistic"):
        assert c.harmonics is None and c.snr_db_range == (20.0, 40.0)  # no truncation artefact
        assert c.webs == (5, 7, 14, 16, 23, 25, 32, 34)
    if name == "paper":
        assert c.harmonics == 40 and c.snr_db_range is None and c.pressure_scatter == 0


def test_switch_pair_probe_is_off_unless_a_config_asks(tmp_path):
    # Every protocol written before the fast solver's switch-pair probe keeps its bits: the probe
    # (on by default in FastSettings) runs in a dataset only where its config sets it.
    from simulate.fast import FastSettings

    assert FastSettings().pair_band_relative > 0
    for name in ("smoke", "realistic", "realistic_union_intact", "realistic_union_intact_snr30"):
        assert load_config(CONFIGS / f"{name}.toml").fast_settings.pair_band_relative == 0.0, name
    asked = load_config(write(tmp_path, SMOKE.replace("chunk_size = 4", "chunk_size = 4\npair_band_relative = 0.05")))
    assert asked.fast_settings.pair_band_relative == 0.05


def test_pin_and_journal_side_webs():
    c = load_config(CONFIGS / "smoke.toml").crankshaft
    pin, journal = crack_webs(c, "pin_side"), crack_webs(c, "journal_side")
    assert pin == (5, 7, 14, 16, 23, 25, 32, 34)  # physics.md D5: element 16 at the pin end
    assert journal == (3, 9, 12, 18, 21, 27, 30, 36)
    assert sorted(crack_webs(c, "all")) == sorted(pin + journal)


@pytest.mark.parametrize("old,new,message", [
    ("rpm_jitter", "rpm_jiter", "rpm_jiter: unknown key"),
    ("seed = 7", "seed = -1", "seed = -1: must be ≥ 0"),
    ("seed = 7", "", "seed: missing"),
    ("depth = [0.05, 0.5]", "depth = [0.05, 1.2]", "crack.depth"),
    ("depth = [0.05, 0.5]", "depth = [0.05, 0.7]", "crack.depth"),  # the default element: a/h ≤ 0.6
    ("depth = [0.05, 0.5]", "depth = [0.5, 0.05]", "low ≤ high"),
    ("webs = [16, 23]", "webs = [16, 17]", "crack.webs"),
    ("webs = [16, 23]", 'webs = "pin"', "crack.webs"),
    ("webs = [16, 23]", 'webs = [16, 23]\nclosed_element = "intakt"', "crack.closed_element"),
    ("webs = [16, 23]", 'webs = [16, 23]\nmodel = "paper"\nclosed_element = "intact"',
     "crack.closed_element = 'intact': cannot go with crack.model = 'paper'"),
    ("rpm = [1200.0, 2400.0]", "rpm = [-100.0, 2400.0]", "operating.rpm"),
    ("rpm = [1200.0, 2400.0]", 'rpm = [1200.0, "fast"]', "operating.rpm"),
    # speeds the fast solver's grid cannot hold, or whose band passes its Nyquist: every sample failed
    ("rpm = [1200.0, 2400.0]", "rpm = [1.0, 2.0]", "operating.rpm: 1 rpm: one engine cycle (120 s) is 12,000,000 steps"),
    ("rpm = [1200.0, 2400.0]", "rpm = [1200.0, 200000.0]", "operating.rpm: 200000 rpm: 80 simulated half-orders exceed"),
    ('harmonics = "all"', "harmonics = 100", "must be ≤ spectra.half_orders = 80"),
    ('harmonics = "all"', "harmonics = 0", "operating.harmonics"),
    ("half_orders = 80", "half_orders = 0", "spectra.half_orders"),
    ("half_orders = 80", "half_orders = 10000000", "spectra.half_orders = 10000000: must be ≤ 3600"),  # the load's series
    ("samples = 12", "samples = 1000000000000", "samples = 1000000000000: must be ≤ 10000000"),  # not 7.3 TiB
    ("snr_db = [20.0, 40.0]", "snr_db = [20.0, nan]", "noise.snr_db"),
    ("peak_pressure_mpa = [4.0, 7.0]", "peak_pressure_mpa = [1.0, 7.0]", "motored peak"),
    ("[tolerances]", "[tolerance]", "tolerance: unknown key"),
    ("section = 0.02", "section = 0.5", "tolerances.section"),
    ("healthy_fraction = 0.3", "healthy_fraction = 1.3", "crack.healthy_fraction"),
    ("chunk_size = 4", "chunk_size = 0", "solver.chunk_size"),
    ("chunk_size = 4", "chunk_size = 4\npair_band_relative = -0.1", "solver.pair_band_relative"),
    ("chunk_size = 4", "chunk_size = 4\npair_band_relative = 2.0", "solver.pair_band_relative"),
    ("chunk_size = 4", "chunk_size = 4\npair_band = 0.05", "solver.pair_band: unknown key"),
    ("half_orders = 80", "half_orders = 80\nmax_hz = 800.0", "spectra.max_hz"),  # < line 41 at 2,400 rpm
    ("half_orders = 80", "half_orders = 80\nmax_hz = -3000.0", "spectra.max_hz"),
    ("half_orders = 80", "half_orders = 80\nmax_hz = 1000.0", "band at the top speed"),  # harmonics below
    ("half_orders = 80", "half_orders = 80\nmin_half_orders = 60", "set spectra.max_hz too"),
    ("half_orders = 80", "half_orders = 80\nmax_hz = 1000.0\nmin_half_orders = 90", "spectra.min_half_orders"),
    ("half_orders = 80", "half_orders = 80\nmax_hz = 1000.0\nmin_half_orders = 0", "spectra.min_half_orders"),
])
def test_bad_config_is_one_line_naming_the_key(tmp_path, old, new, message):
    assert old in SMOKE
    text = SMOKE.replace(old, new)
    if "band at the top speed" in message:
        text = text.replace('harmonics = "all"', "harmonics = 60")  # 60 > the 50 lines below 1 kHz at 2,400 rpm
    with pytest.raises(InputError) as info:
        load_config(write(tmp_path, text))
    text = str(info.value)
    assert message in text and "\n" not in text


def test_channel_typo_and_missing_crankshaft(tmp_path):
    with pytest.raises(InputError, match="spectra.channels"):
        load_config(write(tmp_path, SMOKE.replace("half_orders = 80", 'half_orders = 80\nchannels = ["torsoin"]')))
    with pytest.raises(InputError, match="cannot read crankshaft file"):
        load_config(write(tmp_path, SMOKE.replace("paper_4cyl.toml", "nope.toml")))
    with pytest.raises(InputError, match="not valid TOML"):
        load_config(write(tmp_path, SMOKE + "\n[[[\n"))


def test_draws_are_per_sample_streams_within_their_ranges():
    c = load_config(CONFIGS / "realistic.toml")
    a = [draw_sample(c, i) for i in (5, 900, 17)]
    b = [draw_sample(c, i) for i in (17, 5, 900)]
    assert a[0] == b[1] and a[1] == b[2] and a[2] == b[0]  # order of drawing does not matter
    draws = [draw_sample(c, i) for i in range(600)]
    healthy = np.mean([not d.cracked for d in draws])
    assert abs(healthy - c.healthy_fraction) < 4 * math.sqrt(0.3 * 0.7 / 600)
    for d in draws:
        assert c.rpm_range[0] <= d.rpm <= c.rpm_range[1]
        assert abs(d.rpm_measured / d.rpm - 1) <= c.rpm_jitter
        assert (d.depth_ratio == 0) != d.cracked and (not d.cracked or 0.02 <= d.depth_ratio <= 0.5)
        assert d.element == c.webs[d.web_index]
        assert all(abs(f - 1) <= 0.2 for f in d.bearing_stiffness_factors)
        assert all(abs(f - 1) <= 0.02 for row in d.section_factors for f in row)
        assert 20 <= d.snr_db <= 40
    assert {d.web_index for d in draws} == set(range(8))
    misfires = np.mean([d.misfire_cylinder > 0 for d in draws])
    assert 0.005 < misfires < 0.07
    case = sample_case(c, draws[0])
    assert case.crack.element == draws[0].element and case.point.harmonics is None
    assert case.point.cylinders is not None and len(case.point.cylinders) == 4
    assert case.settings.hysteresis_relative == 1e-3


def test_band_fixed_in_hz_keeps_the_lines_below_max_hz():
    from simulate.protocol import band_lines

    # half-order k sits at k·rpm/120 Hz: 3 kHz is line 600 at 600 rpm, 120 at 3,000 rpm
    assert band_lines(600, 3000.0, 600.0) == 600 and band_lines(600, 3000.0, 3000.0) == 120
    assert band_lines(600, 3000.0, 1234.0) == int(3000.0 * 120 / 1234.0) == 291
    assert band_lines(240, 3000.0, 600.0) == 240  # never more than the stored K
    assert band_lines(240, None, 3000.0) == 240  # no band: every stored line
    # The union with a half-order band: at least min_lines, never more than the stored K.
    assert band_lines(600, 3000.0, 3000.0, 240) == 240 and band_lines(600, 3000.0, 600.0, 240) == 600
    assert band_lines(600, 3000.0, 1234.0, 240) == 291 and band_lines(200, 3000.0, 3000.0, 240) == 200


def test_closed_element_reaches_the_crack_of_every_sample(tmp_path):
    from simulate.protocol import draw_sample, sample_case

    plain = load_config(CONFIGS / "smoke.toml")
    intact = load_config(write(tmp_path, SMOKE.replace("webs = [16, 23]", 'webs = [16, 23]\nclosed_element = "intact"')))
    assert plain.closed_element == "paper" and intact.closed_element == "intact"
    for config, expected in ((plain, "paper"), (intact, "intact")):
        case = sample_case(config, draw_sample(config, 0))
        assert case.crack.options.closed_element == expected
        assert case.crack.options.tractions == "exact"  # the crack model's other options are kept


def test_the_free_strip_element_takes_deeper_dataset_cracks(tmp_path):
    """a/h up to 0.6 with the default element (its 3D torsion table's range), to the strip limit
    with model = "exact"."""
    assert 'model = "' not in SMOKE.split("[crack]")[1].split("[")[0]
    text = SMOKE.replace("depth = [0.05, 0.5]", 'depth = [0.05, 0.7]\nmodel = "exact"')
    assert load_config(write(tmp_path, text)).depth_range == (0.05, 0.7)
