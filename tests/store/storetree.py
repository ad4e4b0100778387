"""Helpers for tests of the linked layout: a digest of the whole store (index and part files)
and a copy of it that keeps the two together (shared with the other tests in ``support``)."""

from __future__ import annotations

from support import copy_store, parts_of, store_digest

__all__ = ["copy_store", "parts_of", "store_digest"]
