"""analysis.records: a record with a date in the future, a malformed code version or a
duplicated id is named and kept out of the ranking, and never hides the valid ones."""

import datetime

from analysis import records
from sph_core.study import sweep

NOW = datetime.datetime(2026, 12, 24, tzinfo=datetime.timezone.utc)


def rec(i, version=None, finished="2026-12-01T10:00:00+00:00"):
    return {"id": f"case-{i}", "code_version": version or sweep.code_version(), "finished_utc": finished}


def test_a_record_from_the_future_or_of_no_code_is_named_and_left_out():
    good = [(f"r{i}.json", rec(i)) for i in range(3)]
    bad = [
        ("future.json", rec(9, version="abcabcabcabc", finished="2099-01-01T00:00:00+00:00")),
        ("abc.json", rec(8, version="abc")),
        ("not-a-time.json", rec(7, finished="yesterday")),
    ]
    keep, problems = records.check(good + bad, now=NOW)
    assert keep == good
    assert len(problems) == 3
    assert "future.json: finished_utc 2099-01-01 is in the future" in problems[0]
    assert "abc.json: code_version 'abc' is not a code fingerprint" in problems[1]
    assert "not-a-time.json: finished_utc 'yesterday' is not an ISO time" in problems[2]
    # within a day ahead (another machine's clock) is no problem
    assert records.time_problem("2026-12-24T20:00:00+00:00", NOW) is None


def test_a_duplicated_id_is_counted_once_and_named():
    a, b = ("a.json", rec(1)), ("b.json", rec(1))
    keep, problems = records.check([a, b, ("c.json", rec(2))], now=NOW)
    assert [p for p, _ in keep] == ["a.json", "c.json"]
    assert problems == ["b.json: the same id 'case-1' as a.json; counted once, from that file"]


def test_the_checked_out_codes_version_has_the_fingerprints_form():
    assert records.version_problem(sweep.code_version()) is None


def test_a_future_record_of_no_code_never_becomes_the_newest_version(tmp_path):
    import json
    from pathlib import Path

    from analysis import accuracy

    sweeps = Path(__file__).resolve().parent.parent / "results" / "sweeps"
    old = sorted(sweeps.glob("stability-*.json"))
    for p in old:
        r = json.loads(p.read_text())
        (tmp_path / p.name).write_text(json.dumps({**r, "code_version": "0123456789ab"}))
    bad = json.loads(old[0].read_text())
    bad.update(id="from-the-future", code_version="abc", finished_utc="2099-01-01T00:00:00+00:00")
    (tmp_path / "from-the-future.json").write_text(json.dumps(bad))
    df, problems = accuracy.load_sweeps(tmp_path, study=False)
    assert len(df) == len(old) and set(df["code_version"]) == {"0123456789ab"}
    assert any("from-the-future.json" in p and "code_version 'abc'" in p for p in problems)
