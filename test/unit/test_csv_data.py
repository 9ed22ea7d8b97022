"""bip_ros.io.csv_data: loading demonstration CSVs and parsing column slices."""
from __future__ import annotations

import numpy as np
import pytest

from bip_ros.io.csv_data import DataError, load_csv, parse_columns


def test_load_csv_values(tmp_path):
    path = tmp_path / 'd.csv'
    path.write_text('1,2.5,-3e-2\n 4 , 5,6\n\n7,8,9\n')
    data = load_csv(path)
    assert data.dtype == float and data.shape == (3, 3)
    np.testing.assert_array_equal(data, [[1, 2.5, -0.03], [4, 5, 6], [7, 8, 9]])


def test_load_csv_single_column_is_2d(tmp_path):
    path = tmp_path / 'd.csv'
    path.write_text('1\n2\n')
    assert load_csv(path).shape == (2, 1)


@pytest.mark.parametrize('text, match', [
    (None, 'no such file'),
    ('', 'empty'),
    ('\n  \n', 'empty'),
    ('1,2\n3,abc\n', 'line 2 column 2: not a number'),
    ('x,y\n1,2\n', 'line 1 column 1'),
    ('1,2\n3,nan\n', 'line 2 column 2.*not a finite'),
    ('1,inf\n', 'not a finite'),
    ('1,2,3\n4,5\n', 'line 2 has 2 columns, line 1 has 3'),
    ('1,2\n3,\n', 'line 2 column 2: not a number'),
])
def test_load_csv_errors(tmp_path, text, match):
    path = tmp_path / 'd.csv'
    if text is not None:
        path.write_text(text)
    with pytest.raises(DataError, match=match) as err:
        load_csv(path)
    assert str(path) in str(err.value)
    assert '\n' not in str(err.value)


def test_load_csv_directory_and_binary(tmp_path):
    with pytest.raises(DataError, match='not a file'):
        load_csv(tmp_path)
    path = tmp_path / 'b.csv'
    path.write_bytes(b'\xff\xfe\x00\x81')
    with pytest.raises(DataError):
        load_csv(path)


def test_data_error_is_a_value_error():
    assert issubclass(DataError, ValueError)


@pytest.mark.parametrize('spec, n, expected', [
    ('0:1', 5, [0]),
    ('0:3', 5, [0, 1, 2]),
    (':3', 5, [0, 1, 2]),
    ('3:', 5, [3, 4]),
    (' 1 : 4 ', 5, [1, 2, 3]),
    ('-2:', 5, [3, 4]),
    (':', 4, [0, 1, 2, 3]),
    ('2', 5, [2]),
    ('0:5', 5, [0, 1, 2, 3, 4]),
])
def test_parse_columns(spec, n, expected):
    assert parse_columns(spec, n) == expected


@pytest.mark.parametrize('spec, n, match', [
    ('0:6', 5, 'out of range'),
    ('7:', 5, 'out of range'),
    ('3:3', 5, 'selects no column'),
    ('4:2', 5, 'selects no column'),
    ('5', 5, 'out of range'),
    ('a:b', 5, 'expected a slice'),
    ('0:3:1', 5, 'expected a slice'),
    ('', 5, 'expected a slice'),
    ('0:1', 0, 'no columns'),
])
def test_parse_columns_rejects(spec, n, match):
    with pytest.raises(DataError, match=match):
        parse_columns(spec, n)
