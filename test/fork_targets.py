"""Console-script targets for ``test_forked.py``: what a forked node process runs."""

from __future__ import annotations

import json
import os
import sys
import time


def report() -> None:
    """Print what the process was given: argv, one variable, its open descriptors, its name."""
    with open('/proc/self/comm') as f:
        comm = f.read().strip()
    print(json.dumps({'argv': sys.argv, 'var': os.environ.get('FORK_TARGET_VAR'),
                      'fds': sorted(int(n) for n in os.listdir('/proc/self/fd')),
                      'comm': comm, 'ppid': os.getppid()}))


def exits() -> None:
    sys.exit(3)


def raises() -> None:
    raise ValueError('boom from a forked child')


def sleeps() -> None:
    print('sleeping', flush=True)
    time.sleep(60)
