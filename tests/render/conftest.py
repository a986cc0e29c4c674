"""``render``'s messages (the ``render`` logger, docs/render.md) at INFO in ``caplog`` for every test here."""

import logging

import pytest


@pytest.fixture(autouse=True)
def _render_messages(caplog):
    caplog.set_level(logging.INFO, logger="render")
