"""Certificates for the robot profile: a CA of the robot's own, the router's server certificate
and one client certificate per identity (its common name is the identity the router's access
control matches), made with the `cryptography` package; and the checks that turn a refused TLS
handshake into a sentence (which certificate, signed by whom, valid until when).

Keys are ECDSA P-256 (rustls, under Zenoh, takes them); private keys are written with mode 0600.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

CA_NAME = "ca"
ROUTER_NAME = "router"


class CertificateError(ValueError):
    """A certificate that cannot work; the message says which and why."""


@dataclass(frozen=True)
class Issued:
    name: str
    certificate: Path
    private_key: Path


def _key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.fchmod(descriptor, 0o600)  # the mode above applies only to a new file
    with os.fdopen(descriptor, "wb") as file:
        file.write(data)


def _write_certificate(path: Path, certificate: x509.Certificate) -> None:
    path.write_bytes(certificate.public_bytes(serialization.Encoding.PEM))


def _name(common_name: str, organisation: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, organisation),
                      x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _san(host: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def create_authority(folder: Path, robot: str, days: int = 3650) -> Issued:
    """A new CA for `robot` in `folder` (ca.pem, ca.key)."""
    key = _key()
    now = datetime.datetime.now(datetime.UTC)
    name = _name(f"{robot} robot CA", robot)
    certificate = (
        x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
        .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                     content_commitment=False, key_encipherment=False,
                                     data_encipherment=False, key_agreement=False, encipher_only=False,
                                     decipher_only=False), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256()))
    issued = Issued(CA_NAME, folder / f"{CA_NAME}.pem", folder / f"{CA_NAME}.key")
    _write_certificate(issued.certificate, certificate)
    _write_key(issued.private_key, key)
    return issued


def issue(authority: Issued, folder: Path, common_name: str, *, hosts: tuple[str, ...] = (),
          server: bool = False, days: int = 825) -> Issued:
    """A certificate signed by `authority`: the router's (server, with `hosts` as its names) or a
    client's (its common name is its identity)."""
    ca_certificate = load_certificate(authority.certificate)
    ca_key = serialization.load_pem_private_key(authority.private_key.read_bytes(), password=None)
    assert isinstance(ca_key, ec.EllipticCurvePrivateKey)
    key = _key()
    now = datetime.datetime.now(datetime.UTC)
    usage = ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH
    organisation = str(ca_certificate.subject.get_attributes_for_oid(NameOID.ORGANIZATION_NAME)[0].value)
    issuer_key = x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key())
    builder = (
        x509.CertificateBuilder().subject_name(_name(common_name, organisation))
        .issuer_name(ca_certificate.subject).public_key(key.public_key())
        .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
        .add_extension(issuer_key, critical=False))
    names = hosts if server else ()
    if server and not names:
        raise CertificateError("the router's certificate needs at least one host name or address")
    if names:
        builder = builder.add_extension(x509.SubjectAlternativeName([_san(h) for h in names]), critical=False)
    certificate = builder.sign(ca_key, hashes.SHA256())
    issued = Issued(common_name, folder / f"{common_name}.pem", folder / f"{common_name}.key")
    _write_certificate(issued.certificate, certificate)
    _write_key(issued.private_key, key)
    return issued


def load_certificate(path: Path) -> x509.Certificate:
    try:
        return x509.load_pem_x509_certificate(path.read_bytes())
    except FileNotFoundError:
        raise CertificateError(f"certificate {path} does not exist") from None
    except ValueError as exc:
        raise CertificateError(f"{path} is not a PEM certificate ({exc})") from None


def common_name(certificate: x509.Certificate) -> str:
    names = certificate.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else ""


def problems(certificate_path: Path, key_path: Path | None, ca_path: Path,
             identity: str | None = None) -> list[str]:
    """Why this certificate would be refused by a router trusting `ca_path`, in words (empty: none
    found). Checks: readable, signed by the CA, within its validity, the key is its key, and its
    common name is the identity the node claims."""
    try:
        certificate, authority = load_certificate(certificate_path), load_certificate(ca_path)
    except CertificateError as exc:
        return [str(exc)]
    found = []
    if certificate.issuer != authority.subject:
        found.append(f"{certificate_path} was issued by {certificate.issuer.rfc4514_string()!r}, "
                     f"not by the robot's CA {authority.subject.rfc4514_string()!r} ({ca_path})")
    else:
        try:
            certificate.verify_directly_issued_by(authority)
        except (InvalidSignature, ValueError, TypeError) as exc:
            found.append(f"{certificate_path} is not signed by the CA in {ca_path} "
                         f"({exc or 'bad signature'})")
    now = datetime.datetime.now(datetime.UTC)
    starts, ends = certificate.not_valid_before_utc, certificate.not_valid_after_utc
    if now < starts:
        found.append(f"{certificate_path} is not valid before {starts:%Y-%m-%d %H:%M} UTC")
    if now > ends:
        found.append(f"{certificate_path} expired on {ends:%Y-%m-%d %H:%M} UTC")
    if key_path is not None:
        try:
            key = serialization.load_pem_private_key(key_path.read_bytes(), password=None)
        except (OSError, ValueError, TypeError) as exc:
            found.append(f"private key {key_path} cannot be read ({exc})")
        else:
            if key.public_key().public_numbers() != certificate.public_key().public_numbers():  # type: ignore[union-attr]
                found.append(f"private key {key_path} is not the key of {certificate_path}")
    if identity is not None and common_name(certificate) != identity:
        found.append(f"{certificate_path} names {common_name(certificate)!r}, but this node claims to be "
                     f"{identity!r}: the router's access control matches the certificate's common name")
    return found
