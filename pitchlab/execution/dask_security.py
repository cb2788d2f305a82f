"""TLS for ``--executor dask --scheduler tls://...``: the ``--scheduler-security FILE`` option.

A dask scheduler reached over plain ``tcp://`` runs whatever any client that reaches it sends,
on every worker: code, not data. With TLS the scheduler and its workers accept only clients
holding a certificate signed by the cluster's CA, and all traffic is encrypted. The client's
credentials are named in a small TOML file (paths relative to the file)::

    ca_file = "ca.pem"          # the cluster's CA certificate (PEM)
    cert = "client.pem"         # this client's certificate, signed by that CA (PEM)
    key = "client-key.pem"      # its unencrypted private key (leave out if ``cert`` holds it)

Every file is opened and checked with Python's :mod:`ssl` (the CA loads, the key matches the
certificate) before anything is written, so a bad file is refused in one line, naming the
field and the file. Without the option, dask's own configuration (``distributed.comm.tls.*``)
still applies, as it does for any dask client.
"""

from __future__ import annotations

import ssl
import tomllib
from dataclasses import dataclass
from pathlib import Path

from pitchlab.core.errors import PitchlabError

FIELDS = {"ca_file": "the cluster's CA certificate (PEM)",
          "cert": "this client's certificate, signed by the cluster's CA (PEM)",
          "key": "the certificate's private key, unencrypted (PEM; optional if cert holds it)"}
REQUIRED = ("ca_file", "cert")


@dataclass(frozen=True)
class ClientTLS:
    """The checked paths of a client's TLS credentials (``key`` None: it is in ``cert``)."""

    ca_file: Path
    cert: Path
    key: Path | None

    def security(self):
        """The ``distributed.security.Security`` of a client that requires encryption."""
        from distributed.security import Security

        return Security(tls_ca_file=str(self.ca_file), tls_client_cert=str(self.cert),
                        tls_client_key=None if self.key is None else str(self.key), require_encryption=True)


def _path(source: Path, table: dict, field: str) -> Path | None:
    if field not in table:
        if field in REQUIRED:
            raise PitchlabError(f"--scheduler-security {source}: missing {field} ({FIELDS[field]})")
        return None
    value = table[field]
    if not isinstance(value, str) or not value:
        raise PitchlabError(f"--scheduler-security {source}: {field} = {value!r}: must be a file path (a string)")
    path = (source.parent / Path(value).expanduser()).resolve()
    if not path.is_file():
        raise PitchlabError(f"--scheduler-security {source}: {field} {path}: "
                            f"{'not a file' if path.exists() else 'no such file'}")
    return path


def load_client_tls(source: Path) -> ClientTLS:
    """Read and check a ``--scheduler-security`` file.

    Parameters
    ----------
    source : Path
        The TOML file (module docstring).

    Returns
    -------
    ClientTLS
        The absolute paths, each file checked: the CA loads as a CA and the key matches the
        certificate.

    Raises
    ------
    PitchlabError
        One line naming the file, the field and what is wrong.
    """
    source = Path(source)
    try:
        table = tomllib.loads(source.read_text(encoding="utf-8"))
    except OSError as exc:
        raise PitchlabError(f"--scheduler-security {source}: cannot read it ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise PitchlabError(f"--scheduler-security {source}: not a TOML file ({exc})") from None
    unknown = sorted(set(table) - set(FIELDS))
    if unknown:
        raise PitchlabError(f"--scheduler-security {source}: unknown key {unknown[0]!r}; allowed: {', '.join(FIELDS)}")
    ca_file, cert, key = (_path(source, table, field) for field in FIELDS)
    try:
        ssl.create_default_context(ssl.Purpose.SERVER_AUTH, cafile=str(ca_file))
    except (ssl.SSLError, OSError, ValueError) as exc:
        raise PitchlabError(f"--scheduler-security {source}: ca_file {ca_file}: not a PEM CA certificate "
                            f"({_why(exc)})") from None
    asked = []

    def no_passphrase():  # dask cannot ask for one: an encrypted key is refused, not prompted for
        asked.append(True)
        return b""

    try:
        ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT).load_cert_chain(str(cert), None if key is None else str(key),
                                                               password=no_passphrase)
    except (ssl.SSLError, OSError, ValueError) as exc:
        pair = f"cert {cert}" + ("" if key is None else f" and key {key}")
        why = ("the key is encrypted; dask cannot ask for its passphrase: decrypt it "
               "(openssl pkey -in KEY -out KEY2)" if asked else
               f"not a PEM certificate and its matching private key ({_why(exc)})")
        raise PitchlabError(f"--scheduler-security {source}: {pair}: {why}") from None
    return ClientTLS(ca_file, cert, key)


def _why(exc: Exception) -> str:
    """An ssl or OS error as a few words (its reason, else its first line)."""
    return str(getattr(exc, "reason", None) or getattr(exc, "strerror", None) or exc).splitlines()[0]


def check_scheduler_security(address: str | None, source: Path | None) -> ClientTLS | None:
    """The client TLS for ``address`` from ``source``, or None; refuse what cannot work.

    A ``tls://`` address needs ``source`` (or dask's own ``distributed.comm.tls`` client
    configuration); ``source`` needs a ``tls://`` address.
    """
    tls_address = address is not None and address.startswith("tls://")
    if source is None:
        if tls_address and not _dask_config_has_client_tls():
            raise PitchlabError(f"--scheduler {address}: a TLS scheduler needs --scheduler-security FILE "
                                "(or dask's distributed.comm.tls.ca-file and client.cert configuration)")
        return None
    if address is None:
        raise PitchlabError("--scheduler-security needs --scheduler tls://HOST:PORT (the LocalCluster started "
                            "here takes no certificates)")
    if not tls_address:
        raise PitchlabError(f"--scheduler {address}: --scheduler-security needs a tls:// address")
    return load_client_tls(source)


def _dask_config_has_client_tls() -> bool:
    try:
        import dask
    except ImportError:
        return False
    return bool(dask.config.get("distributed.comm.tls.ca-file", None)
                and dask.config.get("distributed.comm.tls.client.cert", None))
