"""Development CA and host certificates: chain, SANs, key modes, refusal to overwrite."""

from __future__ import annotations

import ipaddress
import stat
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from glareguard.deploy.certs import HostSpec, describe, make_ca, make_dev_pki, make_host_cert
from glareguard.errors import ConfigError, InputError


def test_parse_host_spec_splits_ips_and_dns() -> None:
    spec = HostSpec.parse("robot1=10.77.0.1, robot1.lan,::1")
    assert spec == HostSpec(name="robot1", ips=("10.77.0.1", "::1"), dns=("robot1.lan",))
    assert HostSpec.parse("edge") == HostSpec(name="edge")


@pytest.mark.parametrize("bad", ["", "-x", "a b", "x" * 64, "robot/1"])
def test_bad_host_names_are_refused(bad: str) -> None:
    with pytest.raises(InputError):
        HostSpec.parse(bad)


def test_ca_signs_host_cert_with_sans_and_both_usages(tmp_path: Path) -> None:
    files = make_dev_pki(tmp_path, [HostSpec.parse("robot1-router=10.77.0.1,robot1.lan")])
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.pem").read_bytes())
    cert = x509.load_pem_x509_certificate(files["robot1-router"].cert.read_bytes())
    # The CA's key verifies the host certificate's signature (raises if not).
    cert.verify_directly_issued_by(ca)
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca is True
    assert cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca is False
    assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == "robot1-router"
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.DNSName) == ["robot1-router", "robot1.lan", "localhost"]
    assert san.get_values_for_type(x509.IPAddress) == [
        ipaddress.ip_address("10.77.0.1"),
        ipaddress.ip_address("127.0.0.1"),
    ]
    eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert set(eku) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}
    assert isinstance(cert.public_key(), ec.EllipticCurvePublicKey)
    assert cert.not_valid_after_utc <= ca.not_valid_after_utc


def test_private_keys_are_owner_only(tmp_path: Path) -> None:
    files = make_dev_pki(tmp_path, [HostSpec.parse("edge")])
    for key in (tmp_path / "ca.key", files["edge"].key):
        assert stat.S_IMODE(key.stat().st_mode) == 0o600
    assert stat.S_IMODE(files["edge"].cert.stat().st_mode) == 0o644


def test_existing_ca_is_kept_and_not_overwritten(tmp_path: Path) -> None:
    make_ca(tmp_path)
    before = (tmp_path / "ca.pem").read_bytes()
    with pytest.raises(ConfigError, match="already holds a CA"):
        make_ca(tmp_path)
    make_dev_pki(tmp_path, [HostSpec.parse("a")])  # reuses the CA
    assert (tmp_path / "ca.pem").read_bytes() == before


def test_host_cert_without_ca_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot load the CA"):
        make_host_cert(tmp_path, HostSpec.parse("a"))


def test_describe_reports_subject_and_sans(tmp_path: Path) -> None:
    files = make_dev_pki(tmp_path, [HostSpec.parse("edge=10.77.0.2")])
    info = describe(files["edge"].cert)
    assert info["subject"] == "edge"
    assert info["issuer"] == "glareguard-dev-ca"
    assert info["sans"] == ["edge", "localhost", "10.77.0.2", "127.0.0.1"]
