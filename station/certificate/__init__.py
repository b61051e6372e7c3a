"""Calibration certificates: certificate.json (the record) and certificate.pdf (the document).

    issued = write_certificate("s.h5", None, "out/")           # identify, then certify
    issued = write_certificate("s.h5", cal, "out/", settings=s)  # certify a calibration
    result = verify_certificate("out/certificate.json", "s.h5")  # result.ok, .differences

Modules: `model` builds the certificate dict from a session and a calibration, `figures`
is the one rounding and printing rule for every figure, `document` reads, validates
(schema/certificate.schema.json) and writes the JSON, `pdf`, `layout` and `plots` render
the PDF, `certify` issues, `verify` checks. docs/certificate.md describes the fields.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.lazy_face import lazy_face

if TYPE_CHECKING:
    from station.certificate.certify import (
        DEFAULT_ACCEPT_RMSE_MM,
        DEFAULT_SETTINGS,
        Issued,
        write_certificate,
    )
    from station.certificate.document import read_certificate, schema, validate_certificate
    from station.certificate.verify import Verification, verify_certificate

# Names resolved on first use (PEP 562): the face imports none of its modules, so a module
# of the package may import a sibling through it (`from station.certificate import
# robustness`) without a loop back through `certify`, and `station --help` pays for none.
_EXPORTS = {
    "DEFAULT_ACCEPT_RMSE_MM": "certify",
    "DEFAULT_SETTINGS": "certify",
    "Issued": "certify",
    "write_certificate": "certify",
    "read_certificate": "document",
    "schema": "document",
    "validate_certificate": "document",
    "Verification": "verify",
    "verify_certificate": "verify",
}

__all__ = [
    "DEFAULT_ACCEPT_RMSE_MM",
    "DEFAULT_SETTINGS",
    "Issued",
    "Verification",
    "read_certificate",
    "schema",
    "validate_certificate",
    "verify_certificate",
    "write_certificate",
]


__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
