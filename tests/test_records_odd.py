"""The other half of the frozen solver records (see tests/test_records.py, whose checks these are)."""

from pathlib import Path

import pytest
from test_records import RECORDS, check_record

ODD = RECORDS[1::2]


@pytest.mark.slow
@pytest.mark.parametrize("path", ODD, ids=[p.stem for p in ODD])
def test_record_reproduced(path: Path):
    check_record(path)
