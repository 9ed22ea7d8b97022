"""The report's optional sections (lag, temporal sweep, recognition): one table in
``experiment/markdown.py``, written in that order, each only when its data is there."""
from __future__ import annotations

import bip_ros.experiment.markdown as md


def test_optional_sections_follow_the_table_order_and_skip_missing_data(monkeypatch):
    monkeypatch.setattr(md, 'lag_markdown', lambda d: [f'lag {d}'] if d else [])
    monkeypatch.setattr(md, '_temporal_section', lambda rows: [f'temporal {len(rows)}'] if rows
                        else [])
    monkeypatch.setattr(md, 'recognition_markdown', lambda d: [f'recog {d}'] if d else [])
    assert md._optional_sections({}, ()) == []
    assert md._optional_sections({'lag': 1, 'recognition': 2}, ['r1', 'r2']) == \
        ['lag 1', 'temporal 2', 'recog 2']
    assert md._optional_sections({'recognition': 3}, ()) == ['recog 3']


def test_the_real_writers_write_nothing_without_data():
    assert md._optional_sections({'lag': None, 'recognition': None}, []) == []
