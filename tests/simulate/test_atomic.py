"""Files written whole or not at all (simulate/atomic.py)."""

import pytest

from simulate.atomic import save_figure, written_whole


def test_a_block_that_fails_leaves_the_old_file_and_no_partial(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with written_whole(path) as partial:
            partial.write_text("half of the new")
            raise KeyboardInterrupt  # killed while writing
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["out.json"]
    with written_whole(path) as partial:
        assert partial.parent == path.parent and partial != path
        partial.write_text("new")
    assert path.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_save_figure_writes_the_format_of_its_suffix(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    png = save_figure(fig, tmp_path / "a.png", dpi=50)
    svg = save_figure(fig, tmp_path / "a.svg", dpi=50)
    plt.close(fig)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and b"<svg" in svg.read_bytes()[:400]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "a.svg"]
