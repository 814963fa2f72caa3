"""hybridshear.workflow.protocol: the ``--until HH:MM`` deadline."""
from __future__ import annotations

import datetime as dt

import pytest

from hybridshear.workflow.protocol import deadline


def test_deadline_is_today_or_tomorrow_at_that_time():
    assert deadline(None) is None and deadline("") is None
    now = dt.datetime.now()
    soon = (now + dt.timedelta(minutes=2)).replace(second=0, microsecond=0)
    past = (now - dt.timedelta(minutes=2)).replace(second=0, microsecond=0)
    if soon.date() != now.date() or past.date() != now.date():
        pytest.skip("too close to midnight")
    assert deadline(soon.strftime("%H:%M")) == soon.timestamp()
    assert deadline(past.strftime("%H:%M")) == (past + dt.timedelta(days=1)).timestamp()
    assert deadline(past.strftime("%H:%M"), next_day=False) == past.timestamp()


@pytest.mark.parametrize("text", ["25:00", "12", "12:00:00", "noon", "12:61"])
def test_an_invalid_deadline_is_refused_naming_the_flag(text):
    with pytest.raises(ValueError, match=r"--until .* is invalid: allowed HH:MM"):
        deadline(text)
