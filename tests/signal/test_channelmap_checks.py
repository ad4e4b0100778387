"""Channel maps: every wrong key or value is a one-line error naming it; a map beside the file is used."""

from __future__ import annotations

import pytest

from aetool.channelmap import beside, load_channel_map, parse_channel_map
from aetool.cli import main
from aetool.errors import InputError

GOOD = """
[channels.encoder]
source = 1
unit = "V"

[channels.pressure]
source = 2
unit = "bar"
scale = 20.0

[crank]
teeth = 60
missing = 2
tdc_offset_deg = 86.5
"""


@pytest.mark.parametrize(
    "text,match",
    [
        ("[channels.ae]\nsource = 0\nscael = 2.0\n", r"\[channels.ae\]: unknown key 'scael'"),
        (
            '[channels.x]\nsource = 0\nrole = "banana"\n',
            r"\[channels.x\] role = 'banana': expected one of",
        ),
        (
            "[channels.ae]\nsource = 0\nscale = nan\n",
            r"\[channels.ae\] scale = nan: expected a finite number",
        ),
        (
            "[channels.ae]\nsource = 0\nscale = inf\n",
            r"\[channels.ae\] scale = inf: expected a finite number",
        ),
        (
            "[channels.ae]\nsource = 0\nscale = 0\n",
            r"\[channels.ae\] scale = 0: expected a non-zero factor",
        ),
        ("[channels.ae]\nsource = 0\noffset = -inf\n", r"\[channels.ae\] offset = -inf"),
        ("[time]\nfs_hz = nan\n", r"\[time\] fs_hz = nan: expected a finite number"),
        ("[time]\nfs_hz = -5\n", r"\[time\] fs_hz = -5: expected > 0 Hz"),
        ("[engine]\nrpm = 0\n", r"\[engine\] rpm = 0: expected a value in \(0, 20000\] rpm"),
        (
            "[engine]\nrpm = -1800\n",
            r"\[engine\] rpm = -1800: expected a value in \(0, 20000\] rpm",
        ),
        (
            "[engine]\ncompression_ratio = 0.5\n",
            r"\[engine\] compression_ratio = 0.5: expected a value in \(1, 40\]",
        ),
        ('[engine]\nrpm = "fast"\n', r"\[engine\] rpm = 'fast': expected a finite number"),
        ("[engine]\nrmp = 1800\n", r"\[engine\]: unknown key 'rmp'"),
        ("[crank]\nteeth = 60.5\n", r"\[crank\] teeth = 60.5: expected a whole number"),
        ('[crank]\nteeth = "60"\n', r"\[crank\] teeth = '60': expected a whole number"),
        ("[crank]\nhysteresis = 0.8\n", r"\[crank\] hysteresis = 0.8: expected 0 < h < 0.5"),
        ("[crank]\ntdc_offset_deg = nan\n", r"\[crank\] tdc_offset_deg = nan"),
        ("[crank]\nthreshold = true\n", r"\[crank\] threshold = True: expected a number or 'auto'"),
        ("[crank]\ntreshold = 1.0\n", r"\[crank\]: unknown key 'treshold'"),
        ("channels = 5\n", r"channels = 5: expected tables \[channels.<name>\]"),
        ('[channels.""]\nsource = 0\n', r'\[channels.""\]: a channel needs a name'),
        (
            "[channels.ae]\nsource = -1\n",
            r"\[channels.ae\] source = -1: expected a name or 0-based index",
        ),
    ],
)
def test_bad_map_is_one_line_error_naming_the_key(text, match):
    with pytest.raises(InputError, match=match) as info:
        parse_channel_map(text)
    assert "\n" not in str(info.value)


def test_good_map_and_defaults():
    cmap = parse_channel_map(GOOD)
    assert [c.role for c in cmap.channels] == ["encoder", "pressure"]
    assert cmap.crank.tdc_offset_deg == 86.5 and cmap.crank.hysteresis is None
    assert parse_channel_map("").crank.tdc_offset_deg is None  # not given: the decoder warns


def test_non_utf8_map(tmp_path):
    path = tmp_path / "latin1.channels.toml"
    path.write_bytes('[channels.ae]\nsource = "Kanal Ä"\n'.encode("latin-1"))
    with pytest.raises(InputError, match=r"latin1.channels.toml: channel map is not UTF-8 text"):
        load_channel_map(path)


def test_map_beside_the_file_is_used(tmp_path, capsys):
    csv = tmp_path / "run.csv"
    csv.write_text(
        "".join(
            f"{i * 1e-5:.5f},{(i // 5) % 2 * 5.0},{1.0 + (i % 100) / 10}\n" for i in range(2000)
        )
    )
    assert beside(csv) is None
    (tmp_path / "run.channels.toml").write_text(
        '[time]\nsource = 0\n\n[channels.encoder]\nsource = 1\nunit = "V"\n\n'
        '[channels.pressure]\nsource = 2\nunit = "bar"\n'
    )
    assert beside(csv) == tmp_path / "run.channels.toml"
    code = main(["ingest", str(csv), "-o", str(tmp_path / "s.h5"), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    import json

    channels = {c["name"]: c["role"] for c in json.loads(out.out)["recordings"][0]["channels"]}
    assert channels == {"encoder": "encoder", "pressure": "pressure"}
