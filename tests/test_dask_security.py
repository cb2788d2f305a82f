"""TLS on the dask path: ``--scheduler-security FILE`` against a TLS LocalCluster with generated
certificates (made with the openssl command), and every bad file refused in one line."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from pitchlab.cli import main

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command for certificates")
BLAS_ONE = {k: "1" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
CAMPAIGN = ["compare", "thesis_12p5deg_bench", "--controllers", "pi", "--seeds", "1", "--executor", "dask"]


def openssl(*args, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def make_ca(folder: Path, name: str) -> None:
    """``NAME-ca.pem`` and ``NAME-ca.key``: a self-signed CA."""
    openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-sha256",
            "-days", "2", "-subj", f"/CN={name} test CA", "-keyout", f"{name}-ca.key", "-out", f"{name}-ca.pem",
            cwd=folder)


def make_cert(folder: Path, ca: str, name: str) -> None:
    """``NAME.pem`` and ``NAME.key``: a certificate signed by the CA ``ca``."""
    openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-sha256",
            "-subj", f"/CN={name}", "-keyout", f"{name}.key", "-out", f"{name}.csr", cwd=folder)
    openssl("x509", "-req", "-in", f"{name}.csr", "-CA", f"{ca}-ca.pem", "-CAkey", f"{ca}-ca.key",
            "-CAcreateserial", "-sha256", "-days", "2", "-out", f"{name}.pem", cwd=folder)


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    """The cluster's CA, a node certificate (scheduler and worker), a client certificate; and a
    client certificate of another CA, and the client key encrypted."""
    folder = tmp_path_factory.mktemp("certs")
    make_ca(folder, "cluster")
    make_cert(folder, "cluster", "node")
    make_cert(folder, "cluster", "client")
    make_ca(folder, "rogue")
    make_cert(folder, "rogue", "stranger")
    openssl("pkey", "-in", "client.key", "-aes256", "-passout", "pass:secret", "-out", "client-encrypted.key",
            cwd=folder)
    return folder


@pytest.fixture(scope="module")
def tls_scheduler(certs):
    """A LocalCluster that speaks TLS only: one worker process; its scheduler's address."""
    import dask
    from distributed import LocalCluster
    from distributed.security import Security

    node = {f"tls_{role}_{part}": str(certs / f"node.{'pem' if part == 'cert' else 'key'}")
            for role in ("scheduler", "worker", "client") for part in ("cert", "key")}
    security = Security(tls_ca_file=str(certs / "cluster-ca.pem"), require_encryption=True, **node)
    with dask.config.set({"distributed.worker.daemon": False}):
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, protocol="tls://",
                               security=security, dashboard_address=None, silence_logs=40, env=BLAS_ONE)
    try:
        assert cluster.scheduler_address.startswith("tls://")
        yield cluster.scheduler_address
    finally:
        cluster.close()


def security_file(folder: Path, text: str) -> Path:
    path = folder / "security.toml"
    path.write_text(text)
    return path


def client_file(certs: Path, folder: Path, cert: str = "client", key: str = "client.key") -> Path:
    """A --scheduler-security file naming the certificates by paths relative to it."""
    rel = os.path.relpath(certs, folder)
    return security_file(folder, f'ca_file = "{rel}/cluster-ca.pem"\ncert = "{rel}/{cert}.pem"\n'
                                 f'key = "{rel}/{key}"\n')


def pitchlab_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "pitchlab", *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **BLAS_ONE})


def assert_refused(r, out: Path, *words) -> None:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert not out.exists()


def test_a_campaign_flies_on_a_tls_scheduler(certs, tls_scheduler, tmp_path):
    out = tmp_path / "c"
    r = pitchlab_cli(*CAMPAIGN, "--scheduler", tls_scheduler, "--scheduler-security",
                     str(client_file(certs, tmp_path)), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "2 runs (2 flown now" in r.stdout
    metrics = pd.read_csv(out / "metrics.csv")
    assert len(list((out / "runs").glob("*.json"))) == 2 and set(metrics["status"]) == {"ok"}


def test_connecting_without_tls_to_a_tls_scheduler_is_refused(tls_scheduler, tmp_path):
    out = tmp_path / "c"
    assert_refused(pitchlab_cli(*CAMPAIGN, "--scheduler", tls_scheduler, "--out", str(out)),
                   out, "needs --scheduler-security")
    plain = tls_scheduler.replace("tls://", "tcp://")  # the same port, spoken to in the clear
    assert_refused(pitchlab_cli(*CAMPAIGN, "--scheduler", plain, "--out", str(out)),
                   out, plain, "cannot reach the dask scheduler", "a TLS scheduler needs tls://")


def test_a_certificate_of_another_ca_is_refused(certs, tls_scheduler, tmp_path):
    out = tmp_path / "c"
    stranger = client_file(certs, tmp_path, cert="stranger", key="stranger.key")
    r = pitchlab_cli(*CAMPAIGN, "--scheduler", tls_scheduler, "--scheduler-security", str(stranger), "--out", str(out))
    assert_refused(r, out, "cannot reach the dask scheduler", "signed by the scheduler's CA")


BAD_FILES = {  # name: (the file's text, or None for no file; words the one line must hold)
    "no file": (None, ("cannot read",)),
    "not TOML": ("ca_file = [", ("not a TOML file",)),
    "unknown key": ('ca_file = "{c}/cluster-ca.pem"\ncert = "{c}/client.pem"\npassword = "x"\n',
                    ("unknown key 'password'", "ca_file, cert, key")),
    "no ca_file": ('cert = "{c}/client.pem"\n', ("missing ca_file",)),
    "no cert": ('ca_file = "{c}/cluster-ca.pem"\n', ("missing cert",)),
    "a number": ('ca_file = 3\ncert = "{c}/client.pem"\n', ("ca_file = 3", "file path")),
    "missing CA file": ('ca_file = "{c}/nosuch.pem"\ncert = "{c}/client.pem"\n',
                        ("ca_file", "nosuch.pem", "no such file")),
    "CA not PEM": ('ca_file = "{c}/node.csr"\ncert = "{c}/client.pem"\nkey = "{c}/client.key"\n',
                   ("ca_file", "node.csr", "not a PEM CA certificate")),
    "key of another cert": ('ca_file = "{c}/cluster-ca.pem"\ncert = "{c}/client.pem"\nkey = "{c}/node.key"\n',
                            ("cert", "client.pem", "node.key", "matching private key")),
    "no key": ('ca_file = "{c}/cluster-ca.pem"\ncert = "{c}/client.pem"\n', ("client.pem", "matching private key")),
    "encrypted key": ('ca_file = "{c}/cluster-ca.pem"\ncert = "{c}/client.pem"\nkey = "{c}/client-encrypted.key"\n',
                      ("client-encrypted.key", "encrypted")),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_a_bad_security_file_is_refused_before_anything_is_written(case, certs, tmp_path, capsys):
    text, words = BAD_FILES[case]
    path = tmp_path / "security.toml"
    if text is not None:
        security_file(tmp_path, text.replace("{c}", str(certs)))
    out = tmp_path / "c"
    code = main([*CAMPAIGN, "--scheduler", "tls://127.0.0.1:9", "--scheduler-security", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert str(path) in lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    assert not out.exists()


@pytest.mark.parametrize("args, words", [
    (["--scheduler", "tcp://127.0.0.1:9"], ("needs a tls:// address",)),
    ([], ("needs --scheduler tls://",)),
    (["--executor", "local"], ("needs --executor dask",)),
])
def test_the_option_without_a_tls_scheduler_is_refused(args, words, certs, tmp_path, capsys):
    out = tmp_path / "c"
    code = main([*CAMPAIGN, *args, "--scheduler-security", str(client_file(certs, tmp_path)), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in err
    assert not out.exists()


def test_a_good_file_gives_a_security_that_requires_encryption(certs, tmp_path):
    from pitchlab.execution.dask_security import load_client_tls

    tls = load_client_tls(client_file(certs, tmp_path))
    security = tls.security()
    assert security.require_encryption is True
    assert Path(security.tls_ca_file) == (certs / "cluster-ca.pem").resolve()
    assert Path(security.tls_client_cert) == (certs / "client.pem").resolve()
    assert Path(security.tls_client_key) == (certs / "client.key").resolve()
