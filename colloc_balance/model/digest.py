"""A model file's identity: the SHA-256 of its text, and the texts a regenerated shipped model replaced."""
from __future__ import annotations

import hashlib

#: Shipped model files regenerated once the importer's fits became the same on every machine, by the SHA-256 of
#: their text: the digests of the texts they replaced. Each differs from the text it replaced in the last written
#: digits of some coefficients (every number within 1e-11 relative or 1e-12 absolute, SI) and in fit terms of at
#: most 3e-16 m that were round-off and are now written as 0: no answer resolves that (a coarse case solved with
#: both texts: the same iterations, objectives equal to 2e-15 relative), so what was solved or found with the
#: replaced text (a finished case, a standing law) is this model's.
REPLACED_MODEL_TEXTS: dict[str, tuple[str, ...]] = {
    # models/gait2392_sagittal.yaml
    "049051799e22e2a4d2fbb7ebe63f74dcea4141ed6cfa3fdc8209e63169d0f495":
        ("32a386c5cb7efc3703b7effdb62590a5070eaa06efbfbaadb9e9b0c396b8d323",),
    # models/gait2392_3d.yaml
    "b00acf49a1c1528fa1e9fe3b0ad59a799e5fa6dd9545a83c176845feb028efb0":
        ("852479a4e847c9f0e8e4fabf5c6a791145a5272b4a1f233cc7de8e44da5d2585",),
}


def text_digest(text: str) -> str:
    """The SHA-256 (hex) of a text's UTF-8 bytes."""
    return hashlib.sha256(text.encode()).hexdigest()


def model_digests(sha256: str) -> list[str]:
    """A model text's digest, then those of the texts it replaced (``REPLACED_MODEL_TEXTS``)."""
    return [sha256, *REPLACED_MODEL_TEXTS.get(sha256, ())]


def same_model(sha256: str, recorded: str) -> bool:
    """True when ``recorded`` (a digest stored with a result) is this model text's or one it replaced."""
    return recorded in model_digests(sha256)
