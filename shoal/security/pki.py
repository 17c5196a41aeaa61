"""The certificates of ``shoal secure --mtls``: a private CA and one certificate per process.

Made with the ``cryptography`` package (the Python Cryptographic Authority's library, the one
``pip`` and most of the Python ecosystem build on): it writes X.509 certificates and PEM keys
that Zenoh's TLS (rustls) reads, with no ``openssl`` command to find, version or parse the
output of. It is imported only here, so the password mode (the default) does not need it.

Keys are ECDSA P-256 (quick to make, accepted by rustls). Each certificate's common name is its
identity (:mod:`.identities`), which Zenoh's access control matches (``cert_common_names``);
a service's certificate serves both as a TLS server and a client and names the hosts it may be
reached at (``localhost``, ``127.0.0.1`` and any ``--host``), which a client checks against the
host it dialled; an agent's or the operator's names no host (they never listen), so it cannot
pass as a server at all.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
from collections.abc import Sequence
from dataclasses import dataclass

from shoal.errors import ShoalError

DEFAULT_HOSTS = ("localhost", "127.0.0.1")


class PkiError(ShoalError):
    """Certificates cannot be made (the message says why)."""


def _crypto():  # noqa: ANN202 - the modules, imported late
    try:
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes, serialization
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
    except ImportError as exc:
        raise PkiError("--mtls needs the 'cryptography' package: pip install cryptography "
                       "(or make venv)") from exc
    return x509, hashes, serialization, ec, ExtendedKeyUsageOID, NameOID


@dataclass(frozen=True)
class Pem:
    """A certificate and its private key, PEM-encoded."""

    cert: bytes
    key: bytes


def _key_pem(key: object) -> bytes:
    _, _, serialization, _, _, _ = _crypto()
    return key.private_bytes(  # type: ignore[attr-defined]
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption())


def _window(days: int) -> tuple[dt.datetime, dt.datetime]:
    if days < 1:
        raise PkiError(f"--days: expected at least 1, got {days}")
    now = dt.datetime.now(dt.UTC)
    return now - dt.timedelta(minutes=5), now + dt.timedelta(days=days)


def make_ca(name: str, days: int) -> Pem:
    """A self-signed CA that signs this run's certificates (``name`` in its common name)."""
    x509, hashes, _, ec, _, oid = _crypto()
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(oid.COMMON_NAME, f"shoal CA {name}")])
    start, end = _window(days)
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(start).not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True,
                                         crl_sign=True, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False,
                                         decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()),
                           critical=False)
            .sign(key, hashes.SHA256()))
    return Pem(cert.public_bytes(_encoding()), _key_pem(key))


def _encoding():  # noqa: ANN202
    _, _, serialization, _, _, _ = _crypto()
    return serialization.Encoding.PEM


def _alt_names(hosts: Sequence[str]) -> list[object]:
    x509 = _crypto()[0]
    names: list[object] = []
    for host in dict.fromkeys(hosts):
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            if not host or any(c.isspace() or c in "/:" for c in host):
                raise PkiError(f"--host: {host!r} is not a host name or an IP address") \
                    from None
            names.append(x509.DNSName(host))
    return names


def issue(ca: Pem, common_name: str, hosts: Sequence[str], days: int) -> Pem:
    """A certificate for ``common_name``, signed by ``ca``, valid as TLS server and client.

    ``hosts`` (its subject alternative names) only for a process that listens.
    """
    x509, hashes, serialization, ec, eku, oid = _crypto()
    ca_cert = x509.load_pem_x509_certificate(ca.cert)
    ca_key = serialization.load_pem_private_key(ca.key, password=None)
    key = ec.generate_private_key(ec.SECP256R1())
    start, end = _window(days)
    name = x509.Name([x509.NameAttribute(oid.COMMON_NAME, common_name)])
    usage = x509.ExtendedKeyUsage([eku.SERVER_AUTH, eku.CLIENT_AUTH])
    authority = x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key())
    builder = (x509.CertificateBuilder().subject_name(name).issuer_name(ca_cert.subject)
               .public_key(key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(start).not_valid_after(min(end, ca_cert.not_valid_after_utc))
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(usage, critical=False)
               .add_extension(authority, critical=False))
    if hosts:
        builder = builder.add_extension(x509.SubjectAlternativeName(_alt_names(hosts)),
                                        critical=False)
    cert = builder.sign(ca_key, hashes.SHA256())  # type: ignore[arg-type]
    return Pem(cert.public_bytes(_encoding()), _key_pem(key))


def common_name(cert_pem: bytes) -> str:
    """The common name of a PEM certificate (to check a folder's files belong together)."""
    x509, _, _, _, _, oid = _crypto()
    cert = x509.load_pem_x509_certificate(cert_pem)
    return str(cert.subject.get_attributes_for_oid(oid.COMMON_NAME)[0].value)
