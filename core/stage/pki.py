"""Application certificates for OPC UA (IEC 62541-6 6.2.2): seamteach's own, generated on
first use and kept in a folder of the data folder, and the servers' certificates it
trusts — pinned on first use (its SHA-256 thumbprint shown, to be confirmed) or placed in
the trusted folder by hand."""

from __future__ import annotations

import datetime
import hashlib
import os
import re
import socket
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import rsa
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID


@dataclass(frozen=True)
class AppCertificate:
    """An application's certificate (DER) and private key (PEM, unencrypted, mode 0600)
    and the application URI the certificate names."""

    certificate: Path
    private_key: Path
    application_uri: str

    @property
    def thumbprint(self) -> str:
        return thumbprint(self.certificate.read_bytes())


def thumbprint(der: bytes) -> str:
    """The SHA-256 thumbprint of a DER certificate, as hex pairs (``ab:cd:…``)."""
    digest = hashlib.sha256(der).hexdigest()
    return ":".join(digest[i:i + 2] for i in range(0, len(digest), 2))


def application_certificate(folder: Path, name: str, application_uri: str, *,
                            days: int = 3650) -> AppCertificate:
    """The certificate of the application ``name`` in ``folder`` (``name.der``,
    ``name.key.pem``), generated the first time: RSA 2048, self-signed, SHA-256, the
    application URI and the host name as subject alternative names, for client and
    server authentication."""
    folder.mkdir(parents=True, exist_ok=True)
    cert_path, key_path = folder / f"{name}.der", folder / f"{name}.key.pem"
    if cert_path.is_file() and key_path.is_file():
        return AppCertificate(cert_path, key_path, application_uri)
    key = rsa.generate_private_key(public_exponent=65537, key_size=2048)
    host = socket.gethostname()
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name),
                         x509.NameAttribute(NameOID.ORGANIZATION_NAME, "seamteach")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=days))
            .add_extension(x509.SubjectAlternativeName([
                x509.UniformResourceIdentifier(application_uri), x509.DNSName(host),
                x509.DNSName("localhost")]), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=True,
                                         key_encipherment=True, data_encipherment=True,
                                         key_agreement=False, key_cert_sign=False,
                                         crl_sign=False, encipher_only=False,
                                         decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.CLIENT_AUTH,
                                                  ExtendedKeyUsageOID.SERVER_AUTH]),
                           critical=False)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()),
                           critical=False)
            .sign(key, hashes.SHA256()))
    key_path.write_bytes(b"")
    os.chmod(key_path, 0o600)
    key_path.write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                           serialization.PrivateFormat.PKCS8,
                                           serialization.NoEncryption()))
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.DER))
    return AppCertificate(cert_path, key_path, application_uri)


def _pin_name(endpoint: str) -> str:
    return re.sub(r"[^A-Za-z0-9.-]+", "_", endpoint).strip("_")[:120] + ".der"


@dataclass(frozen=True)
class Trust:
    """What the trust store says of a server's certificate: ``trusted`` (pinned before,
    or pinned now on first use: ``first_use``), its ``thumbprint`` and, when refused,
    the ``pinned`` thumbprint it differs from."""

    trusted: bool
    thumbprint: str
    first_use: bool = False
    pinned: str = ""


def check_server(trusted_dir: Path, endpoint: str, der: bytes, *, pin_first_use: bool
                 ) -> Trust:
    """Is the certificate ``der`` the server at ``endpoint`` presents the one trusted for
    it (``trusted_dir``/<endpoint>.der)? With none trusted yet and ``pin_first_use`` it is
    pinned now (a ``first_use`` trust the console shows, with its thumbprint, to be
    confirmed); without, it is refused."""
    seen = thumbprint(der)
    pin = trusted_dir / _pin_name(endpoint)
    if pin.is_file():
        pinned = thumbprint(pin.read_bytes())
        return Trust(pinned == seen, seen, pinned=pinned)
    if not pin_first_use:
        return Trust(False, seen)
    trusted_dir.mkdir(parents=True, exist_ok=True)
    pin.write_bytes(der)
    return Trust(True, seen, first_use=True)


def trust_server(trusted_dir: Path, endpoint: str, der: bytes) -> Path:
    """Trust ``der`` for ``endpoint`` (replacing a pin: the operator confirmed a changed
    certificate)."""
    trusted_dir.mkdir(parents=True, exist_ok=True)
    pin = trusted_dir / _pin_name(endpoint)
    pin.write_bytes(der)
    return pin
