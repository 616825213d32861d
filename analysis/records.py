"""Checks a sweep or peer-study record passes before it is ranked (which code version is
"the newest", which records a table shows): a record must not be able to hide the others.

- ``finished_utc`` in the future (more than :data:`FUTURE_SLACK` after now) or not an ISO
  time: the record cannot be placed in time, so it never decides the newest version;
- ``code_version`` not of the fingerprint's form (:data:`CODE_VERSION`: 12 lower-case letters
  or digits; :func:`sph_core.study.fingerprint.modules_fingerprint` gives 12 hex digits): no
  code made it;
- the same ``id`` in more than one file: counted once (the first file by name), the others
  named.

:func:`check` returns the records to keep and one line per problem (for "Problems found");
``analysis.accuracy.load_sweeps`` is meant to call it on its parsed records before it
chooses the code version (``_current``).
"""

from __future__ import annotations

import datetime
import re

CODE_VERSION = re.compile(r"[0-9a-z]{12}")
FUTURE_SLACK = datetime.timedelta(days=1)  # clocks differ by seconds to hours, not days


def _now() -> datetime.datetime:
    return datetime.datetime.now(datetime.timezone.utc)


def time_problem(value, now: datetime.datetime | None = None) -> str | None:
    """Why ``value`` (a record's ``finished_utc``, ISO 8601) cannot rank a record: not a
    time, or later than ``now`` (default: the current UTC time) plus :data:`FUTURE_SLACK`;
    None where it can (or is absent)."""
    if value is None:
        return None
    try:
        when = datetime.datetime.fromisoformat(str(value))
    except ValueError:
        return f"finished_utc {str(value)[:40]!r} is not an ISO time"
    if when.tzinfo is None:
        when = when.replace(tzinfo=datetime.timezone.utc)
    if when > (now or _now()) + FUTURE_SLACK:
        return f"finished_utc {when:%Y-%m-%d} is in the future"
    return None


def version_problem(value) -> str | None:
    """Why ``value`` is no code version (:data:`CODE_VERSION`); None where it is one."""
    if isinstance(value, str) and CODE_VERSION.fullmatch(value):
        return None
    return f"code_version {str(value)[:40]!r} is not a code fingerprint (12 letters or digits)"


def check(records, now: datetime.datetime | None = None) -> tuple[list, list[str]]:
    """``records``: (path, parsed record) pairs, in the order to keep first. Returns the
    pairs that may be ranked and the problems of the others, one line each naming the
    file: a record with a wrong time or code version, or a second record of an id."""
    keep, problems, first = [], [], {}
    for path, rec in records:
        why = version_problem(rec.get("code_version")) or time_problem(rec.get("finished_utc"), now)
        if why:
            problems.append(f"{path}: {why}; the record is left out, so it cannot hide the others")
            continue
        rid = rec.get("id")
        if rid in first:
            problems.append(f"{path}: the same id {rid!r} as {first[rid]}; counted once, from that file")
            continue
        first[rid] = path
        keep.append((path, rec))
    return keep, problems
