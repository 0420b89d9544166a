"""Credentials taken out of URLs before anything is written that others may read.

A source may be `s3://KEY:SECRET@bucket/drive.log` or a signed `https://...?X-Amz-Signature=`
URL; a fleet's table, per-log documents, run.json, worst.json and the lines on stderr, and
a recording's command line, are shared and attached to reports, so they show
`s3://***@bucket/drive.log`. What fetches the log keeps the URL itself.
"""

from __future__ import annotations

import re
from typing import Any

MASK = "***"

# scheme://userinfo@ : up to the last "@" before the path, so a password holding "@" goes too
_USERINFO = re.compile(r"(?P<scheme>\b[A-Za-z][A-Za-z0-9+.-]*://)[^/\s?#]*@")
# ?name=value where the name says it is a secret (signed URLs, SAS tokens, API keys)
_SECRET_QUERY = re.compile(
    r"(?P<name>[?&][^=&#\s]*(?:sig|token|secret|passw|pwd|credential|key|auth)[^=&#\s]*=)"
    r"[^&#\s]*",
    re.IGNORECASE,
)


def redact(text: str) -> str:
    """`text` with every URL's user and password, and secret query values, masked."""
    if "://" not in text:
        return text
    text = _USERINFO.sub(lambda m: f"{m['scheme']}{MASK}@", text)
    return _SECRET_QUERY.sub(lambda m: f"{m['name']}{MASK}", text)


def redact_all(value: Any) -> Any:
    """`value` with `redact` applied to every string in it (keys too), for a JSON document."""
    if isinstance(value, str):
        return redact(value)
    if isinstance(value, dict):
        return {redact_all(k): redact_all(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [redact_all(v) for v in value]
    return value
