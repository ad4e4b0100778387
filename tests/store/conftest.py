"""``layout``: run a test once per store layout (stores it creates in-process take it; a test
that starts a subprocess passes ``--layout`` itself)."""

from __future__ import annotations

import pytest

from aetool.store import LAYOUTS


@pytest.fixture(params=LAYOUTS)
def layout(request, monkeypatch):
    from aetool import store as store_module

    monkeypatch.setattr(store_module, "NEW_STORE_LAYOUT", request.param)
    return request.param
