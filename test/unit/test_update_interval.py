"""The update-interval rule every caller steps a filter by (core/filters.update_interval,
start_intervals): a hand gap longer than the cap may not push the phase further."""
import pytest

from bip_ros.core.filters import MAX_UPDATE_INTERVAL_S, start_intervals, update_interval


@pytest.mark.parametrize('dt, want', [(None, 0.0), (-0.2, 0.0), (0.0, 0.0), (0.033, 0.033),
                                      (MAX_UPDATE_INTERVAL_S, MAX_UPDATE_INTERVAL_S),
                                      (3.0, MAX_UPDATE_INTERVAL_S)])
def test_update_interval_clips_to_the_cap(dt, want):
    assert update_interval(dt) == pytest.approx(want)


def test_start_intervals_first_is_one_period_then_stamp_differences():
    samples = [(1.0, 'a'), (1.1, 'b'), (1.05, 'c'), (4.0, 'd')]
    got = list(start_intervals(samples, 20.0))
    assert [s for s, _, _ in got] == [1.0, 1.1, 1.05, 4.0]
    assert [y for _, y, _ in got] == ['a', 'b', 'c', 'd']
    assert [dt for _, _, dt in got] == pytest.approx([0.05, 0.1, 0.0, MAX_UPDATE_INTERVAL_S])
    assert list(start_intervals([], 30.0)) == []
