"""Pipeline settings whose size sets a run's work and memory are bounded when the configuration
is loaded: any value is either inside the documented bounds and kept, or a one-line error naming
the table, the key and the range — never a run that asks for gigabytes."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from aetool.errors import InputError
from aetool.signal.pipeline import BOUNDS, parse_config

VALUES = st.one_of(
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12),
    st.sampled_from([1e8, 1e-9, 10**8, 0, 1]),
)


@pytest.mark.parametrize(("section", "key"), sorted(BOUNDS), ids=lambda k: str(k))
@given(value=VALUES)
def test_bounded_setting_is_kept_or_refused_in_one_line(section, key, value):
    lo, hi, _ = BOUNDS[(section, key)]
    text = f"[{section}]\n{key} = {value!r}\n"
    if key == "hop":  # hop may not exceed nperseg: give it room so that only the bound speaks
        text += "nperseg = 65536\n"
    if key == "nperseg":
        text += "hop = 1\n"
    try:
        cfg = parse_config(text)
    except InputError as exc:
        message = str(exc)
        assert "\n" not in message and f"[{section}] {key}" in message
        if isinstance(value, float) and not value.is_integer() and isinstance(lo, int):
            return  # "expected an integer"
        inside = lo <= value <= hi
        assert not inside or key.endswith("bin_deg"), message  # bins must also divide 720°
        return
    assert lo <= getattr(getattr(cfg, section), key) <= hi


@pytest.mark.parametrize(
    "text",
    [
        "[events]\nn_boot = 100000000",
        "[stft]\nnperseg = 100000000",
        "[angle]\nbin_deg = 1e-9",
        "[stft]\nbin_deg = 1e-9",
    ],
)
def test_the_costly_settings_are_refused(text):
    with pytest.raises(InputError, match=r"expected a value in \[\d.*\]"):
        parse_config(text)
