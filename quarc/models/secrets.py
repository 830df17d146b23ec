"""Kept for imports of ``quarc.models.secrets``: the secrets module is :mod:`quarc.secrets`
(below every layer, so that every writer of files can guard what it writes)."""

from quarc.secrets import (MASK, Secret, is_known_secret, masked, public_options, public_url, redact,  # noqa: F401
                           register_url, scrub_known)
