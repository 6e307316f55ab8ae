"""A sweep on a TLS Dask cluster, and nobody else gets in.

Throw-away certificates (``openssl``: a CA, and certificates it signs for the scheduler, the
worker and the client; a second CA signs an intruder's), a ``dask scheduler --protocol tls``
and one ``dask worker`` on 127.0.0.1 requiring them. ``fsw-cell sweep --scheduler tls://...
--tls-ca-file --tls-cert --tls-key`` runs a 2-run sweep through them; Dask's own configuration
(``DASK_DISTRIBUTED__COMM__TLS__*``) works as well. Refused: a client without certificates,
a TLS client that trusts the CA but has no certificate of its own (the scheduler ends the
handshake), one whose certificate another CA signed (the scheduler answers "unknown ca"), and
a plain ``tcp://`` client of the same port — none of them connects, and the sweep command says
so in one line.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import time

from process_helpers import die_with_this_process
import psutil
import pytest
import yaml

from launch_scripts.app.sweep_dask import client_security, plain_scheduler_warning
from launch_scripts.app.sweep_results import read_results


BIN = Path(sys.executable).parent
SPEC = {'name': 'tls_test', 'scenario': 'short_weld', 'duration': 1.0, 'record': 'summary',
        'grid': {'force_controller.law': ['robust', 'pi']},
        'metrics': ['sim_time', 'messages_published']}
_EXT = ('basicConstraints=CA:FALSE\nkeyUsage=digitalSignature\n'
        'extendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=IP:127.0.0.1\n'
        'subjectKeyIdentifier=hash\nauthorityKeyIdentifier=keyid\n')


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(['openssl', *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def _ca(d: Path, name: str) -> None:
    _openssl('req', '-x509', '-newkey', 'ec', '-pkeyopt', 'ec_paramgen_curve:prime256v1',
             '-nodes', '-keyout', f'{name}.key', '-out', f'{name}.pem', '-days', '1', '-subj',
             f'/CN=fsw-cell test {name}', cwd=d)


def _signed(d: Path, name: str, ca: str) -> None:
    (d / 'ext.cnf').write_text(_EXT)
    _openssl('req', '-newkey', 'ec', '-pkeyopt', 'ec_paramgen_curve:prime256v1', '-nodes',
             '-keyout', f'{name}.key', '-out', f'{name}.csr', '-subj', f'/CN={name}', cwd=d)
    _openssl('x509', '-req', '-in', f'{name}.csr', '-CA', f'{ca}.pem', '-CAkey', f'{ca}.key',
             '-CAcreateserial', '-out', f'{name}.pem', '-days', '1', '-extfile', 'ext.cnf',
             cwd=d)


@pytest.fixture(scope='module')
def certs(tmp_path_factory):
    d = tmp_path_factory.mktemp('tls')
    _ca(d, 'ca')
    _ca(d, 'other_ca')
    for name in ('scheduler', 'worker', 'client'):
        _signed(d, name, 'ca')
    _signed(d, 'intruder', 'other_ca')
    return d


def _tls_args(d: Path, role: str) -> list[str]:
    return ['--tls-ca-file', str(d / 'ca.pem'), '--tls-cert', str(d / f'{role}.pem'),
            '--tls-key', str(d / f'{role}.key')]


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if not k.startswith('DASK_')}


@pytest.fixture(scope='module')
def tls_cluster(certs, tmp_path_factory):
    """``dask scheduler --protocol tls`` + one ``dask worker``, on 127.0.0.1; the address."""
    logs = tmp_path_factory.mktemp('tls_cluster')
    sched_file = logs / 'scheduler.json'
    procs = [subprocess.Popen(
        [str(BIN / 'dask'), 'scheduler', '--protocol', 'tls', '--host', '127.0.0.1', '--port',
         '0', '--no-dashboard', '--dashboard-address', '127.0.0.1:0', '--scheduler-file',
         str(sched_file), *_tls_args(certs, 'scheduler')],
        env=_env(), stdout=subprocess.DEVNULL, stderr=open(logs / 'scheduler.log', 'w'),
        preexec_fn=die_with_this_process)]
    try:
        deadline = time.monotonic() + 60.0
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())['address']
        assert address.startswith('tls://127.0.0.1:')
        procs.append(subprocess.Popen(
            [str(BIN / 'dask'), 'worker', address, '--host', '127.0.0.1', '--nthreads', '1',
             '--nworkers', '1', '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
             '--name', 'tls-w0', *_tls_args(certs, 'worker')],
            env=_env(), stdout=subprocess.DEVNULL, stderr=open(logs / 'worker.log', 'w'),
            preexec_fn=die_with_this_process))
        from distributed import Client
        from distributed.security import Security
        sec = Security(tls_ca_file=str(certs / 'ca.pem'), tls_client_cert=str(
            certs / 'client.pem'), tls_client_key=str(certs / 'client.key'),
            require_encryption=True)
        with Client(address, timeout='30s', security=sec) as client:
            client.wait_for_workers(1, timeout=60)
        listening = {c.laddr.ip for p in procs for q in [psutil.Process(p.pid)]
                     + psutil.Process(p.pid).children(recursive=True)
                     for c in q.net_connections(kind='inet') if c.status == psutil.CONN_LISTEN}
        assert listening == {'127.0.0.1'}
        yield address, sec
    finally:
        if len(procs) == 2:
            from distributed import Client
            try:
                with Client(address, timeout='10s', security=sec) as client:
                    client.shutdown()
            except OSError:
                pass
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _sweep(tmp_path: Path, out: str, *args: str, env: dict[str, str] | None = None
           ) -> subprocess.CompletedProcess[str]:
    spec = tmp_path / 'spec.yaml'
    spec.write_text(yaml.safe_dump(SPEC, sort_keys=False))
    return subprocess.run([str(BIN / 'fsw-cell'), 'sweep', str(spec), '--out',
                           str(tmp_path / out), '-q', *args], env=env or _env(), cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_a_sweep_runs_on_a_tls_cluster_with_the_certificates(tmp_path, certs, tls_cluster):
    address, _ = tls_cluster
    done = _sweep(tmp_path, 'tls', '--scheduler', address, *_tls_args(certs, 'client'))
    assert done.returncode == 0, done.stderr[-2000:]
    assert 'warning' not in done.stderr
    rows = read_results(tmp_path / 'tls' / 'results.csv')
    assert [r['run'] for r in rows] == ['0', '1']
    for row in rows:
        assert row['status'] != 'failed' and row['error'] == '', row
        assert float(row['sim_time']) == pytest.approx(1.0)
        assert int(row['messages_published']) > 1000
    # The same through Dask's own configuration instead of the options.
    env = {**_env(), 'DASK_DISTRIBUTED__COMM__TLS__CA_FILE': str(certs / 'ca.pem'),
           'DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT': str(certs / 'client.pem'),
           'DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY': str(certs / 'client.key')}
    done = _sweep(tmp_path, 'tls_config', '--scheduler', address, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert len(read_results(tmp_path / 'tls_config' / 'results.csv')) == 2


_REFUSED = '''
import json, sys
from distributed import Client
from distributed.security import Security
address, security = sys.argv[1], json.loads(sys.argv[2])
sec = Security(**security, require_encryption=True) if security else None
try:
    client = Client(address, timeout='5s', security=sec)
except Exception as exc:  # what a refused client gets depends on where it was stopped
    print(f'{type(exc).__name__}: {exc}')
else:
    client.close()
    print('CONNECTED')
'''


def _refused(address: str, **security: str) -> str:
    """The error of a client connecting to ``address`` with ``security`` (fails the test if
    it connects). The client runs in its own process: once in CI a refused client never
    returned from distributed's ``Client`` (its 5 s timeout notwithstanding) and hung the
    suite; a client still unconnected after 60 s was not let in either (refused by silence),
    and is killed."""
    try:
        out = subprocess.run([sys.executable, '-c', _REFUSED, address, json.dumps(security)],
                             capture_output=True, text=True, timeout=60.0, env=_env())
    except subprocess.TimeoutExpired:
        return 'no answer in 60 s: the connection hung, never established'
    assert out.returncode == 0, out.stderr[-2000:]
    got = out.stdout.strip().splitlines()[-1]
    assert got != 'CONNECTED', f'a client with {security or "no certificates"} connected'
    return got


def _handshake_without_certificate(address: str, certs: Path) -> str:
    """A TLS client that trusts the cluster's CA but has no certificate of its own: the
    scheduler ends the connection (its refusal arrives with the first read under TLS 1.3)."""
    import socket
    import ssl
    host, port = address[len('tls://'):].rsplit(':', 1)
    ctx = ssl.create_default_context(cafile=str(certs / 'ca.pem'))
    ctx.check_hostname = False
    with socket.create_connection((host, int(port)), timeout=10) as raw:
        try:
            with ctx.wrap_socket(raw) as tls:
                tls.sendall(b'\0' * 8)
                got = tls.recv(1)
        except (ssl.SSLError, OSError) as exc:
            return f'{type(exc).__name__}: {exc}'
    raise AssertionError(f'the scheduler answered a client without a certificate: {got!r}')


@pytest.mark.slow
def test_a_client_without_the_clusters_certificates_is_refused(tmp_path, certs, tls_cluster):
    address, _ = tls_cluster
    print('no certificates:', _refused(address))
    print('CA only:', _refused(address, tls_ca_file=str(certs / 'ca.pem')))
    print('TLS without a client certificate:', _handshake_without_certificate(address, certs))
    print('intruder:', _refused(address, tls_ca_file=str(certs / 'ca.pem'),
                                tls_client_cert=str(certs / 'intruder.pem'),
                                tls_client_key=str(certs / 'intruder.key')))
    print('plain tcp:', _refused(address.replace('tls://', 'tcp://')))
    # The sweep command: one line each, exit status 2, nothing run.
    done = _sweep(tmp_path, 'none', '--scheduler', address)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f'fsw-cell sweep: error: --scheduler {address}: TLS needs the CA and a client '
        'certificate: --tls-ca-file CA.pem --tls-cert CLIENT.pem --tls-key CLIENT.key, or '
        'distributed.comm.tls.ca-file and .client.cert/.client.key in the Dask configuration']
    done = _sweep(tmp_path, 'intruder', '--scheduler', address, '--tls-ca-file',
                  str(certs / 'ca.pem'), '--tls-cert', str(certs / 'intruder.pem'),
                  '--tls-key', str(certs / 'intruder.key'))
    assert done.returncode == 2
    [line] = done.stderr.strip().splitlines()
    assert line.startswith(f'fsw-cell sweep: error: --scheduler {address}: cannot connect')
    done = _sweep(tmp_path, 'tcp', '--scheduler', address.replace('tls://', 'tcp://'))
    assert done.returncode == 2
    [line] = done.stderr.strip().splitlines()
    assert 'cannot connect' in line
    for out in ('none', 'intruder', 'tcp'):
        assert not (tmp_path / out / 'results.csv').exists()


@pytest.mark.slow
def test_tls_options_are_checked_before_anything_starts(tmp_path, certs):
    cases = [
        (None, dict(ca_file=str(certs / 'ca.pem')),
         '--tls-ca-file: TLS is for a cluster given by --scheduler tls://HOST:PORT, not the '
         'local cluster'),
        ('tcp://127.0.0.1:1', dict(ca_file=str(certs / 'ca.pem'), cert=str(certs / 'client.pem'),
                                   key=str(certs / 'client.key')),
         '--tls-ca-file, --tls-cert, --tls-key: TLS is for a cluster given by --scheduler '
         'tls://HOST:PORT, not --scheduler tcp://127.0.0.1:1'),
        ('tls://127.0.0.1:1', dict(ca_file=str(certs / 'ca.pem')),
         '--scheduler tls://127.0.0.1:1: TLS needs --tls-cert too'),
        ('tls://127.0.0.1:1', dict(ca_file=str(certs / 'nope.pem'),
                                   cert=str(certs / 'client.pem')),
         f'--tls-ca-file {certs / "nope.pem"}: no such file'),
        ('tls://127.0.0.1:1', dict(ca_file=str(certs / 'ext.cnf'), cert=str(certs / 'client.pem'),
                                   key=str(certs / 'client.key')),
         'TLS files refused (CA '),
        ('tls://127.0.0.1:1', dict(ca_file=str(certs / 'ca.pem'), cert=str(certs / 'client.pem'),
                                   key=str(certs / 'intruder.key')),
         'TLS files refused (CA '),
    ]
    for scheduler, files, text in cases:
        with pytest.raises(ValueError) as err:
            client_security(scheduler, **files)
        assert str(err.value).startswith(text), str(err.value)
    # The command says it in one line, before it reads the spec (here: a file that is not one).
    (tmp_path / 'not_a_spec.yaml').write_text('[')
    done = subprocess.run([str(BIN / 'fsw-cell'), 'sweep', str(tmp_path / 'not_a_spec.yaml'),
                           '--scheduler', 'tls://127.0.0.1:1', '--tls-ca-file',
                           str(certs / 'ca.pem')], env=_env(), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        'fsw-cell sweep: error: --scheduler tls://127.0.0.1:1: TLS needs --tls-cert too (the '
        'CA of the cluster and the certificate of this client)']


@pytest.mark.slow
def test_a_plain_scheduler_on_another_host_is_warned_about():
    for address in ('tcp://10.0.0.5:8786', 'tcp://cluster.example.org:8786', '10.0.0.5:8786'):
        text = plain_scheduler_warning(address)
        assert text == (f'fsw-cell sweep: warning: {address} is neither encrypted nor '
                        'authenticated: whoever reaches that scheduler runs code on its '
                        'workers; use a TLS cluster (tls://, --tls-ca-file/--tls-cert/'
                        '--tls-key)')
    for address in ('tcp://127.0.0.1:8786', 'tcp://localhost:8786', 'tcp://[::1]:8786',
                    'tls://10.0.0.5:8786'):
        assert plain_scheduler_warning(address) is None
