"""The README stays true: its parameter tables are the nodes' declarations."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_parameter_tables_are_current():
    tables = subprocess.run([sys.executable, str(ROOT / 'tools' / 'param_tables.py')],
                            capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    assert tables in (ROOT / 'README.md').read_text(), 'run: python tools/update_readme_params.py'
