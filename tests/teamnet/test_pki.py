"""teamnet.pki: what a certificate says, and that nothing is overwritten."""

from __future__ import annotations

import ipaddress
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from teamnet.errors import InvalidName
from teamnet.pki import PkiError, TeamCA, files_for


def test_a_robot_certificate_names_the_robot_and_its_hosts_signed_by_the_team_ca(
    tmp_path: Path,
) -> None:
    ca = TeamCA.create(tmp_path, "csf-team-ca", valid_days=30)
    files = ca.issue("alpha", ["10.0.0.12", "alpha.local"], valid_days=7)
    assert files == files_for(tmp_path, "alpha")
    cert = x509.load_pem_x509_certificate(files.certificate.read_bytes())
    root = x509.load_pem_x509_certificate(ca.root.read_bytes())
    cn = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
    assert cn == "alpha"
    assert cert.issuer == root.subject
    cert.verify_directly_issued_by(root)  # raises if the signature does not check out
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.DNSName) == ["localhost", "alpha.local"]
    assert ipaddress.ip_address("10.0.0.12") in san.get_values_for_type(x509.IPAddress)
    usage = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert set(usage) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}
    lifetime = cert.not_valid_after_utc - cert.not_valid_before_utc
    assert 7 * 86400 <= lifetime.total_seconds() <= 7 * 86400 + 600  # 7 days + clock slack
    assert (files.private_key.stat().st_mode & 0o777) == 0o600


def test_a_loaded_ca_issues_for_a_new_member_and_never_overwrites(tmp_path: Path) -> None:
    TeamCA.create(tmp_path).issue("alpha")
    before = files_for(tmp_path, "alpha").private_key.read_bytes()
    ca = TeamCA.load(tmp_path)
    ca.issue("delta")  # a new member, same CA
    with pytest.raises(PkiError, match="exists already"):
        ca.issue("alpha")
    with pytest.raises(PkiError, match="exists already"):
        TeamCA.create(tmp_path)
    assert files_for(tmp_path, "alpha").private_key.read_bytes() == before
    delta = x509.load_pem_x509_certificate(files_for(tmp_path, "delta").certificate.read_bytes())
    assert isinstance(delta.public_key(), ec.EllipticCurvePublicKey)


def test_bad_names_and_missing_files_are_clear_errors(tmp_path: Path) -> None:
    ca = TeamCA.create(tmp_path / "ca")
    with pytest.raises(InvalidName):
        ca.issue("../alpha")  # a name is one key chunk, and a file name
    with pytest.raises(PkiError, match="no usable ca.pem and ca.key"):
        TeamCA.load(tmp_path / "nowhere")
    with pytest.raises(PkiError, match="at least 1"):
        ca.issue("alpha", valid_days=0)
