"""The team's certificates for mutual TLS: one private CA, one certificate per robot.

With `tls = "mtls"` and `acl = true` (teamnet.zconfig) a certificate's common name (CN) is
the robot's identity on every link, so it must be the robot's name exactly. Each
certificate is for both ends of a link (server and client use) and names the host names and
addresses the robot is reached at (subject alternative names): zenoh checks the listener's
name against the endpoint it connected to.

Files, in one directory: `ca.pem` (the team CA, on every robot), `ca.key` (its key: keep it
off the robots, it makes new members), `<name>.crt` and `<name>.key` per robot, router and
reader. Keys are written with mode 0600 and never overwritten.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from teamnet.errors import TeamnetError
from teamnet.keys import check_name

CA_CERTIFICATE: Final = "ca.pem"
CA_KEY: Final = "ca.key"
# Every certificate also names the local host, so a robot's own tools reach it on loopback.
LOCAL_HOSTS: Final = ("localhost", "127.0.0.1", "::1")
# Certificates made a moment "in the past" still verify on a robot whose clock lags a bit.
_CLOCK_SLACK: Final = datetime.timedelta(minutes=5)


class PkiError(TeamnetError):
    """The certificates cannot be made or read (the message says which file and why)."""


@dataclass(frozen=True, slots=True)
class IssuedFiles:
    certificate: Path
    private_key: Path


def files_for(directory: Path, name: str) -> IssuedFiles:
    """Where the certificate and key of `name` live in a team's certificate directory."""
    return IssuedFiles(directory / f"{name}.crt", directory / f"{name}.key")


def _refuse_existing(*paths: Path) -> None:
    """Before writing a pair: neither may exist (no half-replaced pair)."""
    for path in paths:
        if path.exists():
            raise PkiError(f"{path} exists already: not overwritten (move it away first)")


def _write_new(path: Path, data: bytes, mode: int) -> None:
    """Write a file that must not exist yet (a key is never silently replaced)."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    except FileExistsError:
        raise PkiError(f"{path} exists already: not overwritten (move it away first)") from None
    except OSError as e:
        raise PkiError(f"{path}: cannot write ({e.strerror})") from None
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),  # zenoh reads the key unattended at start
    )


def _san(hosts: Iterable[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for host in dict.fromkeys(hosts):  # in order, once each
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


class TeamCA:
    """The team's certificate authority in `directory` (ca.pem, ca.key)."""

    def __init__(
        self, directory: Path, key: ec.EllipticCurvePrivateKey, cert: x509.Certificate
    ) -> None:
        self.directory = directory
        self._key = key
        self._cert = cert

    @property
    def root(self) -> Path:
        return self.directory / CA_CERTIFICATE

    @classmethod
    def create(cls, directory: Path, name: str = "csf-team-ca", valid_days: int = 3650) -> TeamCA:
        """A new CA: writes ca.pem and ca.key (0600) into `directory` (made if missing)."""
        if valid_days < 1:
            raise PkiError(f"valid_days={valid_days}: must be at least 1")
        directory.mkdir(parents=True, exist_ok=True)
        _refuse_existing(directory / CA_KEY, directory / CA_CERTIFICATE)
        key = ec.generate_private_key(ec.SECP256R1())
        subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
        now = datetime.datetime.now(datetime.UTC)
        cert = (
            x509.CertificateBuilder()
            .subject_name(subject)
            .issuer_name(subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - _CLOCK_SLACK)
            .not_valid_after(now + datetime.timedelta(days=valid_days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(
                x509.KeyUsage(
                    digital_signature=False,
                    content_commitment=False,
                    key_encipherment=False,
                    data_encipherment=False,
                    key_agreement=False,
                    key_cert_sign=True,
                    crl_sign=True,
                    encipher_only=False,
                    decipher_only=False,
                ),
                critical=True,
            )
            .sign(key, hashes.SHA256())
        )
        _write_new(directory / CA_KEY, _key_pem(key), 0o600)
        _write_new(directory / CA_CERTIFICATE, cert.public_bytes(serialization.Encoding.PEM), 0o644)
        return cls(directory, key, cert)

    @classmethod
    def load(cls, directory: Path) -> TeamCA:
        """The CA made earlier in `directory` (to add a member)."""
        try:
            cert = x509.load_pem_x509_certificate((directory / CA_CERTIFICATE).read_bytes())
            key = serialization.load_pem_private_key(
                (directory / CA_KEY).read_bytes(), password=None
            )
        except (OSError, ValueError) as e:
            raise PkiError(f"{directory}: no usable {CA_CERTIFICATE} and {CA_KEY} ({e})") from None
        if not isinstance(key, ec.EllipticCurvePrivateKey):
            raise PkiError(f"{directory / CA_KEY}: not an EC key")
        return cls(directory, key, cert)

    def issue(
        self, common_name: str, hosts: Sequence[str] = (), valid_days: int = 365
    ) -> IssuedFiles:
        """`<common_name>.crt` and `.key` (0600): a certificate for both ends of a link,
        naming the local host and `hosts` (names or addresses the node is reached at)."""
        check_name(common_name, "certificate name")
        if valid_days < 1:
            raise PkiError(f"valid_days={valid_days}: must be at least 1")
        files = files_for(self.directory, common_name)
        _refuse_existing(files.certificate, files.private_key)
        key = ec.generate_private_key(ec.SECP256R1())
        now = datetime.datetime.now(datetime.UTC)
        not_after = min(now + datetime.timedelta(days=valid_days), self._cert.not_valid_after_utc)
        cert = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)]))
            .issuer_name(self._cert.subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - _CLOCK_SLACK)
            .not_valid_after(not_after)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(_san((*LOCAL_HOSTS, *hosts)), critical=False)
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                critical=False,
            )
            .sign(self._key, hashes.SHA256())
        )
        _write_new(files.private_key, _key_pem(key), 0o600)
        _write_new(files.certificate, cert.public_bytes(serialization.Encoding.PEM), 0o644)
        return files
