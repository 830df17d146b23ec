"""A run's configuration as the app shows it: no key, token or password, whatever the file holds.

``config.json`` records option values; quarc never writes a key there, but a hand-edited file,
another tool's config or a backend option could hold one. Values under secret-sounding names
are masked, strings are scrubbed of key-shaped text, and URLs lose their credentials.
"""

from __future__ import annotations

import re

from quarc.secrets import MASK, public_url, redact

_SECRET_NAME = re.compile(r"key|token|secret|passw|pwd|auth|credential|cookie|session|bearer", re.IGNORECASE)
#: Names that sound secret but hold none: the name of the key's variable, whether one was set.
_HARMLESS = {"key_env", "api_key_env", "api_key_set"}
_REVISION = re.compile(r"^[0-9a-f]{40}(\+dirty)?$")
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://\S+$")


def public_config(obj, name: str = ""):
    """``obj`` (a config.json record) with every secret masked."""
    if isinstance(obj, dict):
        return {k: (MASK if _SECRET_NAME.search(str(k)) and str(k) not in _HARMLESS and v not in (None, "", False)
                    else public_config(v, str(k))) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [public_config(v, name) for v in obj]
    if isinstance(obj, str):
        if name == "git_revision" and _REVISION.match(obj):
            return obj
        if _URL.match(obj):
            obj = public_url(obj) or obj
        return redact(obj)
    return obj
