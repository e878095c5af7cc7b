"""Options of the backend tests: `--update-golden` rewrites tests/golden/*.{h,c,py} from the .asp files.

pytest only reads options from the conftest files of the paths it is given, so name this folder:
`pytest tests/backend --update-golden` (or set IDIPSC_UPDATE_GOLDEN=1 with any pytest command).
"""

from __future__ import annotations

import os

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite the golden .h/.c/.py files of tests/golden from their .asp programs")


@pytest.fixture
def update_golden(request: pytest.FixtureRequest) -> bool:
    return bool(request.config.getoption("--update-golden", default=False)) or \
        os.environ.get("IDIPSC_UPDATE_GOLDEN") == "1"
